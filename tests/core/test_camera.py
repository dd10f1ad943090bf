"""The one pinhole camera model (pushaff.core.camera): its projection inverts its
back-projection, and it reads the sim camera's rendered depth as the scene's geometry."""

import numpy as np

from pushaff.core.camera import (
    backproject,
    camera_points,
    plane_points,
    project,
    project_in_front,
)
from pushaff.core.geometry import rotvec_matrix, to_object


def tilted_camera() -> tuple[np.ndarray, np.ndarray]:
    """A non-square K off-centre and a camera 1.2 m up, looking down and turned."""
    K = np.array([[610.0, 0.0, 318.5], [0.0, 605.0, 241.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = rotvec_matrix([0.1, -0.2, 0.7]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.05, -0.3, 1.2]
    return K, T


def test_project_inverts_backproject():
    K, T = tilted_camera()
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [640, 480], (50, 2))
    z = rng.uniform(0.5, 2.0, 50)
    xyz = backproject(uv, z, K, T)
    assert np.allclose(project(xyz, K, T), uv, atol=1e-9)
    assert np.allclose(camera_points(xyz, T)[:, 2], z, atol=1e-12)  # z is optical depth
    assert np.allclose(plane_points(uv, 0.1, K, T), project_plane_back(uv, 0.1, K, T))


def project_plane_back(uv, height, K, T):
    """Where the ray of each pixel meets z = height, found by bisection on depth."""
    lo, hi = np.full(len(uv), 0.01), np.full(len(uv), 10.0)
    for _ in range(80):
        mid = (lo + hi) / 2
        above = backproject(uv, mid, K, T)[:, 2] > height
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    return backproject(uv, lo, K, T)[:, :2]


def test_project_in_front_refuses_points_behind_the_camera():
    K, T = tilted_camera()
    ahead = backproject(np.array([[100.0, 100.0]]), np.array([1.0]), K, T)
    behind = backproject(np.array([[100.0, 100.0]]), np.array([-1.0]), K, T)
    assert np.allclose(project_in_front(ahead, K, T), project(ahead, K, T))
    assert project_in_front(np.vstack([ahead, behind]), K, T) is None


def test_model_reads_the_sim_cameras_depth_as_the_scene(square):
    from pushaff.objects.params import ObjectParams
    from pushaff.sim import SimConfig, SimWorld

    shape = square
    with SimWorld(SimConfig(camera_tilt=20.0, camera_target=(0.02, -0.01))) as world:
        world.load_object(shape, ObjectParams(com=shape.centroid))
        pose = np.array([0.02, -0.01, 0.4])
        world.set_object_pose(pose)
        img = world.render()
    K, T, depth, mask = img["K"], img["camera_T_world"], img["depth"], img["mask"]
    rows, cols = np.nonzero(mask)
    inner = np.array([[cols.mean(), rows.mean()]])  # the object's top face
    table = np.array([[5.0, 5.0], [120.0, 10.0], [10.0, 118.0]])  # corners: the table
    for uv, height in ((inner, shape.thickness), (table, 0.0)):
        z = depth[uv[:, 1].astype(int), uv[:, 0].astype(int)]
        xyz = backproject(np.floor(uv), z, K, T)
        assert np.allclose(xyz[:, 2], height, atol=1.5e-3)
        assert np.allclose(project(xyz, K, T), np.floor(uv), atol=1e-9)
    # every object pixel seen from above is a point of its top face, inside its outline
    pts = backproject(np.c_[cols, rows], depth[rows, cols], K, T)
    top = np.abs(pts[:, 2] - shape.thickness) < 1.5e-3
    assert top.mean() > 0.8  # the rest: the side faces a tilted camera sees
    inside = shape.signed_distance(to_object(pose, pts[top, :2]))
    assert inside.max() < 1e-3
