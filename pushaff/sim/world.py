"""The pybullet world: table, one pushable object, a cylindrical pusher and a camera.

`SimConfig` (settings), `SimPushResult` (one executed push) and `SimWorld`, which builds
bodies from `pushaff.sim.bodies`, loads the object, steps, and takes its pusher from
`pushaff.sim.pusher` and its table and camera from `pushaff.sim.render`. Every `SimWorld`
owns its own DIRECT physics client, so several worlds per process are fine. Why the
bodies, contacts and pushes are built as they are: docs/reference/simulator.md.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from pushaff.core.errors import ConfigError, require
from pushaff.core.geometry import rotate_cs
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.objects.polygon import ShapeError
from pushaff.objects.shape import Shape
from pushaff.sim.bodies import (
    body_geometry,
    extrusion_obj,
    limit_surface_ratio,
    pressure_limit_surface_ratio,
    prism_obj,
    slab_inertia,
    spread_feet,
    support_feet,
    urdf_origin,
)
from pushaff.sim.pusher import SimPusher, SimPushResult
from pushaff.sim.render import SimCamera

__all__ = ["MAX_TILT_DEG", "SimConfig", "SimPushResult", "SimWorld"]

# ==== configuration =========================================================================


@dataclass
class SimConfig:
    """Simulation settings, SI units: a sim rig config's `world` (conf/rig/sim.yaml), which
    states only what differs from these defaults."""

    time_step: float = 1.0 / 120.0  # s; 120 Hz with 20 iterations matches 960 Hz (notes)
    solver_iterations: int = 20
    gravity: float = 9.81
    push_speed: float = 0.02  # m/s
    pusher_radius: float = PUSHER_RADIUS  # m, the MIT Push Dataset tip
    pusher_length: float = 0.04  # m
    pusher_gap: float = 0.002  # m between the table and the pusher's lower end
    pusher_mass: float = 0.001  # kg of the tip link: friction hangs ~75 % of its weight
    # on the object (a 10 g tip added 1.4 % to the table load, 1 g adds 0.16 %)
    pusher_z_force: float = 0.05  # N the z joint resists beyond the tip's weight
    pusher_max_force: float = 200.0  # N of the x/y motors
    clearance: float = 0.002  # m between pusher and outline when a push starts (rig)
    n_feet: int = 12  # n_hull_feet on the convex hull + interior cells (support_feet)
    n_hull_feet: int = 4
    foot_inset: float = 0.0015  # m between a foot's centre and the outline
    foot_radius: float = 0.001  # m
    hull_lift: float = 0.001  # m between table and hull; only the feet touch
    collision_margin: float = 0.001  # m; pybullet's default margin of URDF meshes
    hull_tolerance: float = 0.00025  # m; outline simplification for collision hulls
    contact_stiffness: float = 1.0e4  # N/m of the object's contacts
    contact_damping: float = 30.0
    contact_breaking_threshold: float = 0.0005  # m; below hull_lift (see __init__)
    contact_force: float = 1e-3  # N of normal force that counts as pusher contact
    lost_distance: float = 0.001  # m of pusher travel without contact that counts as lost
    settle_speed: float = 1e-4  # m/s (and rad/s x 0.05 m) below which the object rests
    settle_time: float = 0.25  # s, at most, after the pusher stops
    release: float = 0.0005  # m the pusher backs off after a push (see _release)
    image_width: int = 128
    image_height: int = 128
    camera_height: float = 1.5  # m above the table; far and narrow: near-orthographic
    camera_fov: float = 15.0  # deg, vertical
    camera_target: tuple[float, float] = (0.0, 0.0)  # table point below the camera
    camera_tilt: float = 0.0  # deg the camera leans back from straight down (about x)
    near: float = 0.5  # m
    far: float = 3.0  # m
    align_pushes: bool = True  # run every push along the world x axis (see push)
    park_xy: tuple[float, float] = (10.0, 10.0)  # where an idle pusher waits (out of view)
    seed: int = 0  # of the feet's k-means
    # ---- appearance and sensor model (rendering only; the defaults are the plain look) --
    table_rgba: tuple[float, ...] = (0.55, 0.55, 0.55, 1.0)
    table_texture: str | None = None  # None: plain; "noise": seeded wood-like texture
    object_rgba: tuple[float, ...] = (0.85, 0.45, 0.15, 1.0)
    light_direction: tuple[float, float, float] | None = None  # None: pybullet's defaults
    light_color: tuple[float, float, float] | None = None  # rgb in [0, 1]
    light_distance: float | None = None
    light_ambient: float | None = None  # TinyRenderer's lightAmbientCoeff
    light_diffuse: float | None = None  # lightDiffuseCoeff
    light_specular: float | None = None  # lightSpecularCoeff
    shadow: bool | None = None
    depth_noise_std: float = 0.0  # m of depth noise at z = 1 m; grows with z^2 (stereo)
    depth_hole_rate: float = 0.0  # fraction of pixels dropped (depth 0) in small blobs
    depth_hole_radius: float = 1.5  # px, radius of a hole blob
    depth_edge_holes: float = 0.0  # probability to drop a pixel at a depth discontinuity
    depth_edge_step: float = 0.005  # m of depth jump to a 4-neighbour that is an edge
    depth_quantisation: float = 0.0  # m, depth rounded to multiples of this (0: off)
    rgb_noise_std: float = 0.0  # additive gaussian rgb noise, fraction of full scale
    rgb_gain: float = 1.0  # exposure: rgb multiplied by this
    render_seed: int = 0  # of the texture and the sensor noise (with a per-render counter)
    rgb_gain_spread: float = 0.0  # exposure variation: gain x (1 + U(-s, s)) per frame
    # ---- realism (pushaff.sim.realism sets these for rig=sim_real; defaults: off) -------
    pressure: str = "elastic"  # support loads: "elastic" (linear, centred on the COM) or
    # "mass" (the object's mass distribution: Shape.limit_surface_ratio(pressure="mass"))
    pressure_l_scale: float = 1.0  # the support's l times this (a base that is not flat)
    pusher_lateral_force: float | None = None  # N the pusher resists across its path
    # (None: pusher_max_force, stiff); a small value is a compliant arm that yields sideways
    pusher_lateral_return: float = 0.01  # x push_speed: how fast the y motor draws it back
    camera_pos_error: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m: the camera really
    # is here relative to where its calibration (camera_T_world) says
    camera_rot_error: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad, rotation vector

    def __post_init__(self):
        self.camera_target = tuple(float(v) for v in self.camera_target)
        self.park_xy = tuple(float(v) for v in self.park_xy)
        self.camera_pos_error = tuple(float(v) for v in self.camera_pos_error)
        self.camera_rot_error = tuple(float(v) for v in self.camera_rot_error)
        self.table_rgba = tuple(float(v) for v in self.table_rgba)
        self.object_rgba = tuple(float(v) for v in self.object_rgba)
        for k in ("light_direction", "light_color"):
            if getattr(self, k) is not None:
                setattr(self, k, tuple(float(v) for v in getattr(self, k)))
        require(self, "rig.world", positive=(
            "time_step", "solver_iterations", "push_speed", "pusher_radius", "pusher_length",
            "image_width", "image_height", "camera_height", "camera_fov", "n_feet",
            "foot_radius", "settle_time"), non_negative=(
            "clearance", "foot_inset", "hull_lift", "collision_margin", "depth_noise_std",
            "depth_hole_rate", "rgb_noise_std", "rgb_gain", "lost_distance", "release",
            "rgb_gain_spread", "pressure_l_scale", "pusher_lateral_force",
            "pusher_lateral_return"))
        self._check_camera()
        if self.pressure not in ("elastic", "mass"):
            raise ConfigError(f"rig.world.pressure={self.pressure!r} is not 'elastic' or 'mass'")
        if self.table_texture not in (None, "noise"):
            raise ConfigError(f"SimConfig: table_texture {self.table_texture!r} is not "
                             "None or 'noise'")

    def _check_camera(self) -> None:
        """A camera that sees the table: above it (tilt under MAX_TILT_DEG from straight
        down), a field of view under 180 deg, and the table point it looks at between its
        clipping planes (a camera that renders no table runs every trial blind)."""
        if not abs(self.camera_tilt) < MAX_TILT_DEG:
            raise ConfigError(f"rig.world.camera_tilt={self.camera_tilt} deg: the camera must look "
                              f"down at the table, |tilt| < {MAX_TILT_DEG} deg")
        if not 0 < self.camera_fov < 180:
            raise ConfigError(f"rig.world.camera_fov={self.camera_fov} deg must be in (0, 180)")
        dist = self.camera_height / math.cos(math.radians(self.camera_tilt))
        if not 0 < self.near < dist < self.far:
            raise ConfigError(f"rig.world.near={self.near} m, far={self.far} m: the table is "
                              f"{dist:.3g} m from the camera (camera_height="
                              f"{self.camera_height}), outside its clipping planes; "
                              "need 0 < near < distance < far")

    @classmethod
    def from_config(cls, cfg=None, **overrides) -> "SimConfig":
        """From a mapping (dict / DictConfig); `_target_` and similar Hydra keys ignored."""
        d = dict(cfg or {})
        d.update(overrides)
        d = {k: v for k, v in d.items() if not str(k).startswith("_")}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise TypeError(f"SimConfig: unknown keys {sorted(unknown)}")
        return cls(**d)


MAX_TILT_DEG = 80.0  # a camera leaning further back sees the table edge-on, if at all

# ==== the world =============================================================================


class SimWorld(SimCamera, SimPusher):
    """A table, at most one object, a pusher and a camera in a private pybullet client."""

    def __init__(self, cfg: SimConfig | None = None):
        self.cfg = cfg or SimConfig()
        self.cid = p.connect(p.DIRECT)
        self._tmp = Path(tempfile.mkdtemp(prefix="pushaff_sim_"))
        self.obj: int | None = None
        self.shape: Shape | None = None
        self.params: ObjectParams | None = None
        self._com3 = np.zeros(3)  # COM in the object link frame
        self.feet = np.zeros((0, 2))  # support feet of the loaded object, object frame
        self._geometry_cache: dict = {}
        self._render_key: tuple[int, ...] = ()  # see seed_render
        self._render_count = 0
        # a small breaking threshold keeps the lifted hull out of the table's contact
        # manifold (22 idle points for butter doubled the step time)
        p.setPhysicsEngineParameter(fixedTimeStep=self.cfg.time_step,
                                    numSolverIterations=self.cfg.solver_iterations,
                                    contactBreakingThreshold=self.cfg.contact_breaking_threshold,
                                    numSubSteps=0, deterministicOverlappingPairs=1,
                                    physicsClientId=self.cid)
        p.setGravity(0, 0, -self.cfg.gravity, physicsClientId=self.cid)
        self.table = self._make_table()
        self.pusher = self._make_pusher()
        self.park_pusher()

    # ---- lifecycle -------------------------------------------------------------------
    def close(self) -> None:
        if self.cid is not None:
            try:
                p.disconnect(physicsClientId=self.cid)
            finally:
                self.cid = None
                shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def call(self, fn, *args, **kw):
        """The pybullet function `fn` on this world's client."""
        return fn(*args, physicsClientId=self.cid, **kw)

    # ---- the object ------------------------------------------------------------------
    def object_geometry(self, shape: Shape) -> dict:
        """Per-shape collision prisms, area samples and foot cells (cached)."""
        key = (shape.name, shape.outline.tobytes())
        if key not in self._geometry_cache:
            self._geometry_cache[key] = body_geometry(shape, self.cfg)
        return self._geometry_cache[key]

    def check_fits(self, shape: Shape) -> None:
        """ShapeError if `shape` does not fit the workspace (an outline in millimetres, or
        a 1 m object: every push of it fails, with a warning each, and no error)."""
        across = float(np.ptp(shape.outline, axis=0).max())
        side = self.workspace()
        if across > side:
            c = self.cfg
            raise ShapeError(f"object '{shape.name}' ({shape.source}) is {across:.3g} m across, "
                             f"larger than the sim rig's workspace, the {side:.3g} m of table "
                             f"the camera sees (camera_height={c.camera_height:g} m, "
                             f"camera_fov={c.camera_fov:g} deg); outline coordinates are "
                             f"metres")

    def load_object(self, shape: Shape, params: ObjectParams) -> int:
        """Build `shape` as a generated URDF (replacing any previous object); returns its id.

        The link frame is the outline frame with z = 0 at the table; the object rests at
        the origin until `set_object_pose`. An object larger than the workspace is refused.
        """
        c = self.cfg
        self.check_fits(shape)
        self.remove_object()
        com = np.asarray(params.com, float)
        geo = self.object_geometry(shape)
        self.feet = feet = self._feet(shape, geo, com)
        tag = uuid.uuid4().hex[:8]  # unique file names: pybullet caches meshes by name
        z0, z1 = c.hull_lift + c.collision_margin, shape.thickness - c.collision_margin
        cols = [f'<collision>{urdf_origin((x, y, c.foot_radius))}<geometry><sphere radius='
                f'"{c.foot_radius:.9g}"/></geometry></collision>' for x, y in feet]
        for i, piece in enumerate(geo["pieces"]):
            f = self._tmp / f"{tag}_hull{i}.obj"
            f.write_text(prism_obj(piece, z0, z1))
            cols.append(f'<collision><geometry><mesh filename="{f}"/></geometry></collision>')
        vis_file = self._tmp / f"{tag}_visual.obj"
        vis_file.write_text(extrusion_obj(shape.outline, 0.0, shape.thickness, geo["tris"]))
        self._com3 = np.array([com[0], com[1], shape.thickness / 2])
        inertia = " ".join(f'{k}="{v:.9g}"' for k, v in
                           slab_inertia(shape, geo["samples"], com, params.mass).items())
        rgba = " ".join(f"{v:.9g}" for v in c.object_rgba)
        urdf = (f'<robot name="{tag}"><link name="object"><inertial>{urdf_origin(self._com3)}'
                f'<mass value="{params.mass:.9g}"/><inertia {inertia}/></inertial>'
                f'<visual><geometry><mesh filename="{vis_file}"/></geometry>'
                f'<material name="obj"><color rgba="{rgba}"/></material></visual>'
                + "".join(cols) + "</link></robot>")
        urdf_file = self._tmp / f"{tag}.urdf"
        urdf_file.write_text(urdf)
        # maximal coordinates (a rigid body, not a one-link multibody): 40 % faster steps
        self.obj = self.call(p.loadURDF, str(urdf_file), useMaximalCoordinates=True,
                             flags=p.URDF_USE_INERTIA_FROM_FILE)
        self.shape, self.params = shape, params
        self._files = [urdf_file, vis_file] + [self._tmp / f"{tag}_hull{i}.obj"
                                               for i in range(len(geo["pieces"]))]
        self.set_friction(params.mu_surface, params.mu_pusher)
        self.call(p.changeDynamics, self.obj, -1, contactStiffness=c.contact_stiffness,
                  contactDamping=c.contact_damping, linearDamping=0.0, angularDamping=0.0,
                  restitution=0.0, rollingFriction=0.0, spinningFriction=0.0)
        # static sinking of the soft feet, so a reset pose starts in equilibrium
        self._sink = params.mass * c.gravity / (len(feet) * c.contact_stiffness)
        self.set_object_pose(np.zeros(3))
        self._check_inertial_frame(geo["pieces"], feet)
        return self.obj

    def _feet(self, shape: Shape, geo: dict, com: np.ndarray) -> np.ndarray:
        """Support feet (`support_feet`) with equal loads centred on the COM, spread to the
        l of `cfg.pressure`, times `cfg.pressure_l_scale`."""
        c = self.cfg
        if c.pressure == "elastic" and c.pressure_l_scale == 1.0:
            return support_feet(shape, geo["pattern"], geo["samples"], com, c.foot_inset)
        l = (shape.limit_surface_ratio(com, pressure="mass") if c.pressure == "mass"
             else pressure_limit_surface_ratio(geo["samples"], com))
        return spread_feet(shape, geo["pattern"], com, l * c.pressure_l_scale, c.foot_inset)

    def limit_surface_ratio(self) -> float:
        """l = m_max / f_max of the loaded object as simulated: sum_i w_i |f_i - c| over
        its feet f_i with the loads w_i of a rigid body on equal springs (`foot_loads`)."""
        self._require_object()
        return limit_surface_ratio(self.feet, np.asarray(self.params.com, float))

    def _check_inertial_frame(self, pieces: list[np.ndarray], feet: np.ndarray) -> None:
        """The base (COM) frame must be the object frame shifted, not rotated.

        pybullet rotates it to the principal axes of a non-diagonal inertia; then the
        bounding box at pose 0 would not be that of the collision pieces.
        """
        lo, hi = (np.array(v)[:2] for v in self.call(p.getAABB, self.obj))
        allp = np.concatenate(pieces)  # feet near an acute tip reach past its pieces
        r = self.cfg.foot_radius
        plo = np.minimum(allp.min(0), feet.min(0) - r)
        phi = np.maximum(allp.max(0), feet.max(0) + r)
        grow = (hi - lo) - (phi - plo)  # margins plus pybullet's AABB padding
        if not (np.allclose(lo + hi, plo + phi, atol=1e-3) and np.all(np.abs(grow) < 1e-2)):
            raise RuntimeError(f"SimWorld: object frame mismatch, AABB {lo} {hi}")

    def set_friction(self, mu_surface: float, mu_pusher: float) -> None:
        """Pybullet multiplies coefficients: table x object(1), pusher x object(1)."""
        self.call(p.changeDynamics, self.table, -1, lateralFriction=mu_surface)
        self.call(p.changeDynamics, self.obj, -1, lateralFriction=1.0)
        self.call(p.changeDynamics, self.pusher, self.tip_link, lateralFriction=mu_pusher)
        if self.params is not None:
            self.params = dataclasses.replace(self.params, mu_surface=mu_surface,
                                              mu_pusher=mu_pusher)

    def remove_object(self) -> None:
        if self.obj is not None:
            self.call(p.removeBody, self.obj)
            for f in self._files:
                f.unlink(missing_ok=True)
            self.obj, self.shape, self.params = None, None, None

    # ---- object pose -----------------------------------------------------------------
    def _require_object(self):
        if self.obj is None:
            raise RuntimeError("SimWorld: no object loaded (call load_object first)")

    def set_object_pose(self, pose) -> None:
        """Place the object's outline frame at (x, y, theta), at rest on its feet."""
        self._require_object()
        self.park_pusher()  # never teleport the object onto the pusher
        self._place_object(pose)

    def _place_object(self, pose) -> None:
        x, y, th = map(float, pose)
        c, s = math.cos(th), math.sin(th)
        cx, cy, cz = self._com3
        pos = [x + c * cx - s * cy, y + s * cx + c * cy, cz - self._sink]
        quat = self.call(p.getQuaternionFromEuler, [0, 0, th])
        self.call(p.resetBasePositionAndOrientation, self.obj, pos, quat)
        self.call(p.resetBaseVelocity, self.obj, [0, 0, 0], [0, 0, 0])

    def object_pose(self) -> np.ndarray:
        """(x, y, theta) of the outline frame (pybullet reports the COM frame)."""
        self._require_object()
        pos, q = self.call(p.getBasePositionAndOrientation, self.obj)
        return self._outline_pose(pos, q)

    def _outline_pose(self, pos, q) -> np.ndarray:
        x, y, z, w = q
        th = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        x, y = np.asarray(pos[:2]) - rotate_cs(self._com3[:2], math.cos(th), math.sin(th))
        return np.array([x, y, th])

    def object_tilt(self) -> float:
        """Angle (rad) between the object's z axis and the world's: 0 when flat."""
        _, q = self.call(p.getBasePositionAndOrientation, self.obj)
        m = np.array(self.call(p.getMatrixFromQuaternion, q)).reshape(3, 3)
        return float(math.acos(min(1.0, m[2, 2])))

    def object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        v, w = self.call(p.getBaseVelocity, self.obj)
        return np.array(v), np.array(w)

    # ---- stepping --------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.call(p.stepSimulation)
