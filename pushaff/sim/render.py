"""The camera of the pybullet world: `SimCamera`, mixed into `pushaff.sim.world.SimWorld`.

It builds the table (plain or textured to the camera's view), places the camera above it
(the pinhole model of `pushaff.core.camera`) and renders rgb, metric depth and the object's
mask through TinyRenderer, with the sensor models of `pushaff.sim.camera`.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from pushaff.core.camera import GL_TO_CV, focal_from_fov, intrinsics, linear_depth
from pushaff.core.geometry import rotvec_matrix
from pushaff.sim.camera import depth_sensor_model, rgb_sensor_model, table_texture, write_png


class SimCamera:
    """The table and camera half of `SimWorld`: what the world looks like and its images.
    Uses the world's client (`call`), config, object and pusher."""

    def _make_table(self) -> int:
        c = self.cfg
        col = self.call(p.createCollisionShape, p.GEOM_PLANE)
        if c.table_texture is None:
            vis = self.call(p.createVisualShape, p.GEOM_BOX, halfExtents=[2, 2, 0.005],
                            visualFramePosition=[0, 0, -0.005], rgbaColor=list(c.table_rgba))
        else:  # a textured square (UVs 0..1) covering the camera's view, centred below it
            half = self._table_half_extent()
            cx, cy = c.camera_target
            obj = self._tmp / "table.obj"
            obj.write_text(
                "".join(f"v {cx + sx * half:.9g} {cy + sy * half:.9g} 0\n"
                        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)))
                + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
                "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
            vis = self.call(p.createVisualShape, p.GEOM_MESH, fileName=str(obj),
                            rgbaColor=[1, 1, 1, 1])
        # a multibody (the default), not maximal coordinates: its contacts get the
        # multibody solver's cone friction, near isotropic
        body = self.call(p.createMultiBody, 0, col, vis)
        if c.table_texture is not None:
            png = self._tmp / "table.png"
            tex = table_texture(c.table_texture, c.table_rgba, size=1024, seed=c.render_seed)
            write_png(png, tex)
            tid = self.call(p.loadTexture, str(png))
            self.call(p.changeVisualShape, body, -1, textureUniqueId=tid)
        return body

    def _table_half_extent(self) -> float:
        """Half side (m) of a square about the camera target that holds the whole view."""
        c = self.cfg
        aspect = max(c.image_width / c.image_height, 1.0)
        t = math.radians(c.camera_tilt)
        reach = c.camera_height / math.cos(t) * math.tan(math.radians(c.camera_fov) / 2)
        return 2.0 * reach * aspect + c.camera_height * abs(math.tan(t)) + 0.1

    def workspace(self) -> float:
        """Side (m) of the square of the table the camera sees about its target: the
        workspace of the rig (a textured table covers about twice it)."""
        c = self.cfg
        reach = c.camera_height * math.tan(math.radians(c.camera_fov) / 2)
        return 2.0 * reach * min(c.image_width / c.image_height, 1.0)

    def camera(self) -> tuple[list, list, np.ndarray, np.ndarray]:
        """(view matrix, projection matrix, K, camera_T_world) of the configured camera.

        camera_T_world is the camera's pose in the world in the OpenCV convention (x right,
        y down, z along the view), the frame K projects from; pixel (u, v) = (column, row)
        with integer coordinates at pixel centres.
        """
        c = self.cfg
        tx, ty = c.camera_target
        t = math.radians(c.camera_tilt)
        eye = [tx, ty - c.camera_height * math.tan(t), c.camera_height]
        view = self.call(p.computeViewMatrix, eye, [tx, ty, 0.0], [0, 1, 0])
        aspect = c.image_width / c.image_height
        proj = self.call(p.computeProjectionMatrixFOV, c.camera_fov, aspect, c.near, c.far)
        f = focal_from_fov(c.image_height, c.camera_fov)
        # principal point measured on TinyRenderer images (tests/sim/test_sim.py): it samples
        # pixels at integer positions and flips rows, so (W/2, H/2 - 1), not the
        # ((W-1)/2, (H-1)/2) of an ideal pixel-centre camera
        k = intrinsics(f, f, c.image_width / 2, c.image_height / 2 - 1)
        gl_T_world = np.array(view).reshape(4, 4).T  # pybullet matrices are column-major
        cam_T = np.linalg.inv(gl_T_world) @ GL_TO_CV
        return view, proj, k, cam_T

    def render(self) -> dict[str, np.ndarray]:
        """rgb (H,W,3) uint8, depth (H,W) float32 metres along the optical axis, mask
        (H,W) bool of the object, K (3,3), camera_T_world (4,4)."""
        c = self.cfg
        view, proj, k, cam_T = self.camera()
        view = self._true_view(view, cam_T)
        light = {kw: v for kw, v in (
            ("lightDirection", c.light_direction), ("lightColor", c.light_color),
            ("lightDistance", c.light_distance), ("shadow", c.shadow),
            ("lightAmbientCoeff", c.light_ambient), ("lightDiffuseCoeff", c.light_diffuse),
            ("lightSpecularCoeff", c.light_specular)) if v is not None}
        if "shadow" in light:
            light["shadow"] = int(bool(light["shadow"]))
        w, h, rgba, zbuf, seg = self.call(p.getCameraImage, c.image_width, c.image_height,
                                          view, proj, renderer=p.ER_TINY_RENDERER, **light)
        rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3].copy()
        zbuf = np.asarray(zbuf, np.float64).reshape(h, w)
        # OpenGL depth buffer in [0, 1] -> metric z of the eye frame
        depth = linear_depth(zbuf, c.near, c.far).astype(np.float32)
        seg = np.asarray(seg).reshape(h, w)
        mask = (seg == self.obj) if self.obj is not None else np.zeros((h, w), bool)
        noisy_depth = (c.depth_noise_std > 0 or c.depth_hole_rate > 0
                       or c.depth_edge_holes > 0 or c.depth_quantisation > 0)
        noisy_rgb = c.rgb_noise_std > 0 or c.rgb_gain != 1.0 or c.rgb_gain_spread > 0
        if noisy_depth or noisy_rgb:
            rng = np.random.default_rng(np.random.SeedSequence(
                [int(c.render_seed), *self._render_key, self._render_count]))
            if noisy_depth:
                depth = depth_sensor_model(
                    depth, rng, noise_std=c.depth_noise_std, hole_rate=c.depth_hole_rate,
                    hole_radius=c.depth_hole_radius, edge_holes=c.depth_edge_holes,
                    edge_step=c.depth_edge_step, quantisation=c.depth_quantisation)
            if noisy_rgb:
                gain = c.rgb_gain * (1.0 + c.rgb_gain_spread * rng.uniform(-1.0, 1.0)) \
                    if c.rgb_gain_spread > 0 else c.rgb_gain
                rgb = rgb_sensor_model(rgb, rng, noise_std=c.rgb_noise_std, gain=gain)
        self._render_count += 1
        return dict(rgb=rgb, depth=depth, mask=mask, K=k, camera_T_world=cam_T)

    def _true_view(self, view: list, cam_T: np.ndarray) -> list:
        """The view matrix of where the camera really is: its calibrated pose `cam_T`
        turned by `camera_rot_error` about the table point below it (camera_target) and
        moved by `camera_pos_error` (extrinsic calibration error; render() still reports
        the calibrated pose). The pivot is on the table because a calibration is fit to
        points there: turned about its own centre, 0.5 deg would move the table 13 mm at
        1.5 m, an error any calibration sees."""
        c = self.cfg
        if not (any(c.camera_pos_error) or any(c.camera_rot_error)):
            return view
        rot, pivot = rotvec_matrix(c.camera_rot_error), np.array([*c.camera_target, 0.0])
        true_T = cam_T.copy()
        true_T[:3, :3] = rot @ cam_T[:3, :3]
        true_T[:3, 3] = pivot + rot @ (cam_T[:3, 3] - pivot) + np.asarray(c.camera_pos_error)
        gl_T_world = GL_TO_CV @ np.linalg.inv(true_T)
        return gl_T_world.T.reshape(-1).tolist()  # column-major, as pybullet's

    def seed_render(self, *key: int) -> None:
        """Key the sensor noise of the following renders: render n after this call draws
        from SeedSequence([render_seed, *key, n]). Without a call the key is empty and n
        counts every render of the world; datagen keys each sample by (seed, index) so a
        sample's noise does not depend on the shard or a resume."""
        self._render_key = tuple(int(v) for v in key)
        self._render_count = 0

    def render_at(self, pose, pusher_xy=None) -> dict[str, np.ndarray]:
        """`render()` of the scene with the object at `pose` and the pusher centre at
        `pusher_xy` (None: parked), the object's base state and the parked pusher then put
        back: the frame of an earlier moment (rig=sim_real's camera latency). The pusher
        must be parked (where the rig leaves it after a push)."""
        self._require_object()
        if not self.pusher_parked():
            raise ValueError("SimWorld.render_at: park the pusher first")
        pos, quat = self.call(p.getBasePositionAndOrientation, self.obj)
        vel, ang = self.call(p.getBaseVelocity, self.obj)
        try:
            self._place_object(pose)
            if pusher_xy is not None:
                self._teleport_pusher(pusher_xy)
            return self.render()
        finally:
            self.call(p.resetBasePositionAndOrientation, self.obj, pos, quat)
            self.call(p.resetBaseVelocity, self.obj, vel, ang)
            self.park_pusher()
