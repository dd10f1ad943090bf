"""The pybullet world: table, one pushable object, a cylindrical pusher and a camera.

`SimConfig` (settings), `SimPushResult` (one executed push) and `SimWorld`, which builds
bodies from `pushaff.sim.bodies`, renders through `pushaff.sim.camera` and pushes. Every
`SimWorld` owns its own DIRECT physics client, so several worlds per process are fine.

Fidelity choices follow `shared/notes/pybullet-pushing.md`, re-measured here (numbers
from `tests/test_sim.py` and `benchmarks/bench_sim.py`):

- The object stands on `n_feet` small sphere feet (`support_feet`): a pattern of
  `n_hull_feet` convex-hull vertices and equal-area cell centres, centred on the COM so
  that all feet carry equal loads (the COM is the centre of pressure, well inside the
  support polygon: no tipping or tilt at rest for any COM `foot_inset` + 1 mm inside the
  outline), spread so that the friction torque is that of a rigid object on an elastic
  table (linear pressure centred on the COM, `pressure_limit_surface_ratio`; uniform for
  the centred COM). `SimWorld.limit_surface_ratio` gives the simulated l. Its hull is
  lifted `hull_lift` so only the feet touch the table, and its contacts are soft
  (stiffness/damping). Measured: sliding force 0.96-1.00 mu m g, torque 0.98-1.01
  mu m g l over yaws and directions (off-centre COMs: 0.94-1.00 of the feet's l).
- Concave outlines become a compound of convex prisms (`convex_decomposition`: ear
  clipping + Hertel-Mehlhorn), as a collision mesh always becomes its convex hull; butter's
  noisy outline is first simplified by `hull_tolerance`. Mesh hulls are inflated by the
  collision margin, so prisms are shrunk by it (`shrink_piece`): contact distances match
  the outline within 0.05 mm (median), up to +0.5 mm at sharp convex corners.
- One URDF link keeps all its collision children (createCollisionShapeArray keeps 16).
- The object is a maximal-coordinates rigid body (40 % faster steps than a one-link
  multibody); the table stays a multibody, whose contacts get Bullet's cone friction (as
  a rigid body, pyramid friction turned centred pushes by up to 30 deg).
- Bullet's friction is still not isotropic in world x/y, so each push runs along the
  world x axis (`align_pushes`, see `SimWorld.push`).
- The pusher is a fixed-base multibody with prismatic x/y joints under POSITION_CONTROL
  (one command per push), re-based along every push so the path is straight, plus a weak
  z joint; its tip is light (1 g), as friction hangs most of the tip's weight on the
  object (10 g added 1.4 % to the table load).
- Friction coefficients multiply: table mu_surface x object 1, pusher mu_pusher x 1.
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
from pushaff.core.geometry import rotate_cs, wrap
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.objects.polygon import (
    ShapeError,
    area_samples,
    signed_area,
    simplify_outline,
    triangulate,
)
from pushaff.objects.shape import Shape
from pushaff.sim.bodies import (
    _origin,
    base_feet,
    convex_pieces,
    extrusion_obj,
    hull_foot_sites,
    kmeans,
    limit_surface_ratio,
    pressure_limit_surface_ratio,
    prism_obj,
    shrink_piece,
    slab_inertia,
    spread_feet,
    support_feet,
)
from pushaff.sim.camera import depth_sensor_model, rgb_sensor_model, table_texture, write_png

# ==== configuration and results =============================================================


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


@dataclass
class SimPushResult:
    """One executed push (world frame). Poses are of the outline frame (x, y, theta)."""

    start: np.ndarray  # (2,) pusher centre at the start
    end: np.ndarray  # (2,) pusher centre at the end (backed off by cfg.release)
    pose: np.ndarray  # (3,) object pose after the object came to rest
    poses_at: np.ndarray  # (len(record_at), 3) object pose when the pusher had travelled d
    record_at: tuple[float, ...]
    touched: bool  # the pusher touched the object at some point
    contact_lost: bool  # never touched, or no contact for the last `lost_distance`+
    path: np.ndarray  # (T, 2) pusher centre after each step
    duration: float  # simulated seconds, settling included
    start_distance: float  # pusher-object distance at the start (< 0: started inside)
    min_distance: float  # smallest pusher-object contact distance seen (penetration < 0)
    stopped_early: bool = False  # ended by stop_on_lost


# ==== the world =============================================================================


class SimWorld:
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

    def _call(self, fn, *args, **kw):
        return fn(*args, physicsClientId=self.cid, **kw)

    # ---- bodies ----------------------------------------------------------------------
    def _make_table(self) -> int:
        c = self.cfg
        col = self._call(p.createCollisionShape, p.GEOM_PLANE)
        if c.table_texture is None:
            vis = self._call(p.createVisualShape, p.GEOM_BOX, halfExtents=[2, 2, 0.005],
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
            vis = self._call(p.createVisualShape, p.GEOM_MESH, fileName=str(obj),
                             rgbaColor=[1, 1, 1, 1])
        # a multibody (the default), not maximal coordinates: its contacts get the
        # multibody solver's cone friction, near isotropic
        body = self._call(p.createMultiBody, 0, col, vis)
        if c.table_texture is not None:
            png = self._tmp / "table.png"
            tex = table_texture(c.table_texture, c.table_rgba, size=1024, seed=c.render_seed)
            write_png(png, tex)
            tid = self._call(p.loadTexture, str(png))
            self._call(p.changeVisualShape, body, -1, textureUniqueId=tid)
        return body

    def _table_half_extent(self) -> float:
        """Half side (m) of a square about the camera target that holds the whole view."""
        c = self.cfg
        aspect = max(c.image_width / c.image_height, 1.0)
        t = math.radians(c.camera_tilt)
        reach = c.camera_height / math.cos(t) * math.tan(math.radians(c.camera_fov) / 2)
        return 2.0 * reach * aspect + c.camera_height * abs(math.tan(t)) + 0.1

    def _make_pusher(self) -> int:
        c = self.cfg
        zc = c.pusher_gap + c.pusher_length / 2
        geo = f'<cylinder radius="{c.pusher_radius:.9g}" length="{c.pusher_length:.9g}"/>'
        slider = ('<inertial><mass value="0.1"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" '
                  'ixy="0" ixz="0" iyz="0"/></inertial>')
        tip = (f'<inertial>{_origin((0, 0, zc))}<mass value="{c.pusher_mass:.9g}"/>'
               '<inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'
               f'<visual>{_origin((0, 0, zc))}<geometry>{geo}</geometry><material name="tip">'
               '<color rgba="0.15 0.15 0.18 1"/></material></visual>'
               f'<collision>{_origin((0, 0, zc))}<geometry>{geo}</geometry></collision>')

        def joint(name, parent, child, axis):
            return (f'<joint name="{name}" type="prismatic"><parent link="{parent}"/>'
                    f'<child link="{child}"/><axis xyz="{axis}"/>{_origin((0, 0, 0))}'
                    '<limit lower="-100" upper="100" effort="1000" velocity="10"/></joint>')

        urdf = ('<robot name="pusher"><link name="world"/>'
                f'<link name="px">{slider}</link><link name="py">{slider}</link>'
                f'<link name="tip">{tip}</link>'
                + joint("x", "world", "px", "1 0 0") + joint("y", "px", "py", "0 1 0")
                + joint("z", "py", "tip", "0 0 1") + '</robot>')
        path = self._tmp / "pusher.urdf"
        path.write_text(urdf)
        # implicit cylinder: the default convex-hull cylinder is inflated by the margin
        body = self._call(p.loadURDF, str(path), useFixedBase=True,
                          flags=p.URDF_USE_IMPLICIT_CYLINDER)
        self.tip_link = 2
        self._call(p.setCollisionFilterPair, body, self.table, self.tip_link, -1, 0)
        weak = c.pusher_mass * c.gravity + c.pusher_z_force
        self._call(p.setJointMotorControl2, body, 2, p.POSITION_CONTROL, targetPosition=0.0,
                   force=weak, positionGain=1.0)
        return body

    def object_geometry(self, shape: Shape) -> dict:
        """Per-shape collision prisms, area samples and foot cells (cached)."""
        key = (shape.name, shape.outline.tobytes())
        if key not in self._geometry_cache:
            c = self.cfg
            simple = simplify_outline(shape.outline, 0.0 if shape.is_convex else c.hull_tolerance)
            pieces = [shrink_piece(simple, idx, c.collision_margin)
                      for idx in convex_pieces(simple)]
            pieces = [q for q in pieces if len(q) >= 3 and signed_area(q) > 1e-9]
            tris = triangulate(shape.outline)
            samples = area_samples(shape.outline, 20000, seed=c.seed, tris=tris)
            sites = hull_foot_sites(shape, c.foot_inset)
            n_hull = min(c.n_hull_feet, len(sites))
            cells = kmeans(samples[:4000], c.n_feet - n_hull, seed=c.seed)
            pattern = base_feet(shape, cells, sites, n_hull)
            self._geometry_cache[key] = dict(pieces=pieces, samples=samples, cells=cells,
                                             tris=tris, pattern=pattern)
        return self._geometry_cache[key]

    def workspace(self) -> float:
        """Side (m) of the square of the table the camera sees about its target: the
        workspace of the rig (a textured table covers about twice it)."""
        c = self.cfg
        reach = c.camera_height * math.tan(math.radians(c.camera_fov) / 2)
        return 2.0 * reach * min(c.image_width / c.image_height, 1.0)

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
        cols = [f'<collision>{_origin((x, y, c.foot_radius))}<geometry><sphere radius='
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
        urdf = (f'<robot name="{tag}"><link name="object"><inertial>{_origin(self._com3)}'
                f'<mass value="{params.mass:.9g}"/><inertia {inertia}/></inertial>'
                f'<visual><geometry><mesh filename="{vis_file}"/></geometry>'
                f'<material name="obj"><color rgba="{rgba}"/></material></visual>'
                + "".join(cols) + "</link></robot>")
        urdf_file = self._tmp / f"{tag}.urdf"
        urdf_file.write_text(urdf)
        # maximal coordinates (a rigid body, not a one-link multibody): 40 % faster steps
        self.obj = self._call(p.loadURDF, str(urdf_file), useMaximalCoordinates=True,
                              flags=p.URDF_USE_INERTIA_FROM_FILE)
        self.shape, self.params = shape, params
        self._files = [urdf_file, vis_file] + [self._tmp / f"{tag}_hull{i}.obj"
                                               for i in range(len(geo["pieces"]))]
        self.set_friction(params.mu_surface, params.mu_pusher)
        self._call(p.changeDynamics, self.obj, -1, contactStiffness=c.contact_stiffness,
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
        lo, hi = (np.array(v)[:2] for v in self._call(p.getAABB, self.obj))
        allp = np.concatenate(pieces)  # feet near an acute tip reach past its pieces
        r = self.cfg.foot_radius
        plo = np.minimum(allp.min(0), feet.min(0) - r)
        phi = np.maximum(allp.max(0), feet.max(0) + r)
        grow = (hi - lo) - (phi - plo)  # margins plus pybullet's AABB padding
        if not (np.allclose(lo + hi, plo + phi, atol=1e-3) and np.all(np.abs(grow) < 1e-2)):
            raise RuntimeError(f"SimWorld: object frame mismatch, AABB {lo} {hi}")

    def set_friction(self, mu_surface: float, mu_pusher: float) -> None:
        """Pybullet multiplies coefficients: table x object(1), pusher x object(1)."""
        self._call(p.changeDynamics, self.table, -1, lateralFriction=mu_surface)
        self._call(p.changeDynamics, self.obj, -1, lateralFriction=1.0)
        self._call(p.changeDynamics, self.pusher, self.tip_link, lateralFriction=mu_pusher)
        if self.params is not None:
            self.params = dataclasses.replace(self.params, mu_surface=mu_surface,
                                              mu_pusher=mu_pusher)

    def remove_object(self) -> None:
        if self.obj is not None:
            self._call(p.removeBody, self.obj)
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
        quat = self._call(p.getQuaternionFromEuler, [0, 0, th])
        self._call(p.resetBasePositionAndOrientation, self.obj, pos, quat)
        self._call(p.resetBaseVelocity, self.obj, [0, 0, 0], [0, 0, 0])

    def object_pose(self) -> np.ndarray:
        """(x, y, theta) of the outline frame (pybullet reports the COM frame)."""
        self._require_object()
        pos, q = self._call(p.getBasePositionAndOrientation, self.obj)
        return self._outline_pose(pos, q)

    def _outline_pose(self, pos, q) -> np.ndarray:
        x, y, z, w = q
        th = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        x, y = np.asarray(pos[:2]) - rotate_cs(self._com3[:2], math.cos(th), math.sin(th))
        return np.array([x, y, th])

    def object_tilt(self) -> float:
        """Angle (rad) between the object's z axis and the world's: 0 when flat."""
        _, q = self._call(p.getBasePositionAndOrientation, self.obj)
        m = np.array(self._call(p.getMatrixFromQuaternion, q)).reshape(3, 3)
        return float(math.acos(min(1.0, m[2, 2])))

    def object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        v, w = self._call(p.getBaseVelocity, self.obj)
        return np.array(v), np.array(w)

    # ---- pusher ----------------------------------------------------------------------
    # The pusher's fixed base is re-placed for every push: origin at the start, x joint
    # along the push. The x motor then runs at push_speed to the end point (one command
    # per push) while the y motor only holds the line: an exactly straight path in any
    # direction, which per-axis speed limits in world x/y do not give.
    def pusher_xy(self) -> np.ndarray:
        return self._pusher_state()[1]

    def pusher_parked(self) -> bool:
        return bool(np.allclose(self.pusher_xy(), self.cfg.park_xy, atol=1e-6))

    def _teleport_pusher(self, xy, direction=(1.0, 0.0)) -> None:
        """Put the pusher at rest at `xy`, its x joint along `direction`."""
        d = np.asarray(direction, float)
        self._pusher_origin = np.array(xy, float)
        self._pusher_dir = d / np.hypot(*d)
        yaw = math.atan2(self._pusher_dir[1], self._pusher_dir[0])
        self._call(p.resetBasePositionAndOrientation, self.pusher, [xy[0], xy[1], 0.0],
                   self._call(p.getQuaternionFromEuler, [0, 0, yaw]))
        for j in range(3):
            self._call(p.resetJointState, self.pusher, j, 0.0, 0.0)
        self._command_pusher(0.0)
        if self.obj is not None:  # drop contacts cached before the jump (ejections)
            self._call(p.setCollisionFilterPair, self.pusher, self.obj, self.tip_link, -1, 0)
            self._call(p.setCollisionFilterPair, self.pusher, self.obj, self.tip_link, -1, 1)

    def _command_pusher(self, travel: float, speed: float | None = None) -> None:
        """Drive the pusher to `travel` along its line at `speed` (default: stop there)."""
        speed = self.cfg.push_speed if speed is None else speed
        # positionGain 1: head for the target at maxVelocity and stop on it; the y motor
        # may correct drift off the line at 1 % of the push speed
        c = self.cfg
        lateral = c.pusher_max_force if c.pusher_lateral_force is None else \
            c.pusher_lateral_force
        for j, target, vmax, force in ((0, travel, speed, c.pusher_max_force),
                                       (1, 0.0, c.pusher_lateral_return * c.push_speed,
                                        lateral)):
            self._call(p.setJointMotorControl2, self.pusher, j, p.POSITION_CONTROL,
                       targetPosition=float(target), targetVelocity=0.0, positionGain=1.0,
                       velocityGain=1.0, maxVelocity=float(vmax), force=float(force))

    def _pusher_state(self) -> tuple[float, np.ndarray]:
        """(travel along the push line, world xy) of the pusher centre."""
        (x, _, _, _), (y, _, _, _) = self._call(p.getJointStates, self.pusher, [0, 1])
        o, (c, s) = self._pusher_origin, self._pusher_dir
        return x, np.array([o[0] + c * x - s * y, o[1] + s * x + c * y])

    def park_pusher(self) -> None:
        """Move the pusher out of the way and out of the camera's view."""
        self._teleport_pusher(self.cfg.park_xy)

    def pusher_object_distance(self, max_distance: float = 0.05) -> float:
        """Signed closest distance between pusher and object (inf if farther)."""
        pts = self._call(p.getClosestPoints, self.pusher, self.obj, max_distance,
                         linkIndexA=self.tip_link)
        return min((c[8] for c in pts), default=math.inf)

    def _contact(self) -> tuple[float, float]:
        """(total normal force, smallest distance) of the pusher-object contacts now."""
        pts = self._call(p.getContactPoints, self.pusher, self.obj, self.tip_link, -1)
        if not pts:
            return 0.0, math.inf
        return sum(c[9] for c in pts), min(c[8] for c in pts)

    # ---- pushing ---------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self._call(p.stepSimulation)

    def push(self, start_xy, u, record_at=(0.01,), stop_on_lost: bool = False,
             callback=None) -> SimPushResult:
        """Place the pusher centre at `start_xy` (outside the object, else ValueError),
        move it by `u` at `push_speed`, and let the object come to rest.

        `poses_at[i]` is the object pose when the pusher had travelled `record_at[i]`
        from `start_xy` (interpolated between steps; the final pose if it never got that
        far). `callback(world)` runs after every step (diagnostics, tests); with
        `cfg.align_pushes` it sees the scene in the push frame.

        With `cfg.align_pushes`, the object (at rest) is first moved into a frame whose
        x axis is the push direction, and back afterwards. Bullet's friction is not
        isotropic in the world's x/y (centred pushes on a square turned 1-2 deg when
        heading 30 or 60 deg off the x axis, at 120 or 480 Hz alike, against 0.004 deg
        along x); aligned, a push's outcome relative to the object no longer depends on
        where it heads in the world.
        """
        self._require_object()
        start, u = np.asarray(start_xy, float), np.asarray(u, float)
        length = float(np.hypot(*u))
        self._teleport_pusher(start)
        if self.pusher_object_distance() < -1e-4:  # the jump would kick the object away
            self.park_pusher()
            raise ValueError(f"SimWorld.push: the pusher at {start} overlaps the object; "
                             "start outside it (SimRig.plan_start backs off)")
        align = self.cfg.align_pushes and length > 0
        frame = self.push_frame(start, u)
        self._place_object(frame.to_local(self.object_pose()))
        self._teleport_pusher(frame.point_to_local(start), frame.dir_to_local(u)
                              if length > 0 else (1.0, 0.0))
        res = self._run_push(length, tuple(float(d) for d in record_at), stop_on_lost,
                             callback)
        if align:  # back to the world: the object rests, the pusher stays where it ended
            self._place_object(frame.to_world(res.pose))
            end_travel = self._pusher_state()[0]
            self._teleport_pusher(start, u)
            self._call(p.resetJointState, self.pusher, 0, end_travel, 0.0)
            self._command_pusher(end_travel)
        res.start = start
        res.pose = frame.to_world(res.pose)
        res.poses_at = np.array([frame.to_world(q) for q in res.poses_at]).reshape(-1, 3)
        res.path = frame.point_to_world(res.path)
        res.end = frame.point_to_world(res.end)
        return res

    def push_frame(self, start_xy, u) -> "_Frame":
        """The frame `push` runs a push from `start_xy` by `u` in (the world's own without
        `cfg.align_pushes`): `to_world` / `point_to_world` turn what a step callback sees
        back into the world."""
        start, u = np.asarray(start_xy, float), np.asarray(u, float)
        if self.cfg.align_pushes and float(np.hypot(*u)) > 0:
            return _Frame(start, math.atan2(u[1], u[0]))
        return _Frame(np.zeros(2), 0.0)

    def pusher_travel(self) -> float:
        """How far the pusher has gone along its current push line."""
        return self._pusher_state()[0]

    def render_at(self, pose, pusher_xy=None) -> dict[str, np.ndarray]:
        """`render()` of the scene with the object at `pose` and the pusher centre at
        `pusher_xy` (None: parked), the object's base state and the parked pusher then put
        back: the frame of an earlier moment (rig=sim_real's camera latency). The pusher
        must be parked (where the rig leaves it after a push)."""
        self._require_object()
        if not self.pusher_parked():
            raise ValueError("SimWorld.render_at: park the pusher first")
        pos, quat = self._call(p.getBasePositionAndOrientation, self.obj)
        vel, ang = self._call(p.getBaseVelocity, self.obj)
        try:
            self._place_object(pose)
            if pusher_xy is not None:
                self._teleport_pusher(pusher_xy)
            return self.render()
        finally:
            self._call(p.resetBasePositionAndOrientation, self.obj, pos, quat)
            self._call(p.resetBaseVelocity, self.obj, vel, ang)
            self.park_pusher()

    def _run_push(self, length, record_at, stop_on_lost, callback) -> SimPushResult:
        """Drive the pusher (already placed) `length` along its line; see `push`."""
        c = self.cfg
        start_distance = self.pusher_object_distance()
        self._command_pusher(length)
        max_steps = int(math.ceil(length / c.push_speed / c.time_step)) + 20 if length else 0
        joints, recorded = [], [None] * len(record_at)
        prev_pose, prev_travel = self.object_pose(), 0.0
        touched, last_contact, min_dist, stopped, steps = False, 0.0, math.inf, False, 0
        # per step only the pusher's joints and contacts are read, by direct pybullet calls
        # (pose, state and contact helpers every step took ~30 % of a push); the object
        # pose only within `window` of a pending record point, where the interpolation
        # needs it (the pusher moves <= push_speed * time_step a step: the same poses)
        cid, pusher, obj, tip, f_min = self.cid, self.pusher, self.obj, self.tip_link, \
            c.contact_force
        step, joint_states, contact_points = p.stepSimulation, p.getJointStates, \
            p.getContactPoints
        window = 4.0 * c.push_speed * c.time_step
        pending = sorted(range(len(record_at)), key=lambda i: record_at[i])
        end, lost_d, joint_ids, append = length - 1e-7, c.lost_distance, (0, 1), joints.append
        while steps < max_steps:  # positional physicsClientId: faster argument parsing
            step(cid)
            steps += 1
            (travel, _, _, _), (lateral, _, _, _) = joint_states(pusher, joint_ids, cid)
            pts = contact_points(pusher, obj, tip, -1, cid)
            if pts:
                if len(pts) == 1:
                    dist, force = pts[0][8], pts[0][9]
                else:
                    dist, force = min(q[8] for q in pts), sum(q[9] for q in pts)
                if dist < min_dist:
                    min_dist = dist
                if force > f_min:
                    touched, last_contact = True, travel
            if pending and travel >= record_at[pending[0]] - window:
                pose = self.object_pose()
                while pending and travel >= record_at[pending[0]]:
                    i = pending.pop(0)
                    recorded[i] = _interp_pose(prev_pose, pose, prev_travel, travel,
                                               record_at[i])
                prev_pose, prev_travel = pose, travel
            append((travel, lateral))
            if callback is not None:
                callback(self)
            if travel >= end:
                break
            if stop_on_lost and touched and travel - last_contact > lost_d:
                self._command_pusher(travel)  # halt where it is
                stopped = True
                break
        steps += self._settle(callback)
        end_travel = self._pusher_state()[0]
        lost = (not touched) or (end_travel - last_contact > c.lost_distance)
        steps += self._release(end_travel, callback)
        end_xy = self._pusher_state()[1]
        pose = self.object_pose()
        poses_at = np.array([pose if r is None else r for r in recorded]).reshape(-1, 3)
        return SimPushResult(start=self._pusher_origin.copy(), end=end_xy, pose=pose,
                             poses_at=poses_at, record_at=record_at, touched=touched,
                             contact_lost=bool(lost), path=self._joints_to_xy(joints),
                             duration=steps * c.time_step, start_distance=start_distance,
                             min_distance=min_dist, stopped_early=stopped)

    def _joints_to_xy(self, joints) -> np.ndarray:
        """World xy (T, 2) of the pusher centre from (travel, lateral) joint positions."""
        j = np.array(joints, float).reshape(-1, 2)
        o, (c, s) = self._pusher_origin, self._pusher_dir
        return np.stack([o[0] + c * j[:, 0] - s * j[:, 1], o[1] + s * j[:, 0] + c * j[:, 1]],
                        axis=1)

    def _release(self, travel: float, callback=None) -> int:
        """Back the pusher off by `release` so the soft contact's compression (~0.2 mm at
        mu m g) no longer pushes; otherwise the object creeps on after the push, and
        re-made contacts (after a teleport) push it again. Returns the steps."""
        c = self.cfg
        if c.release <= 0 or self._contact()[0] <= 0:
            return 0
        self._command_pusher(travel - c.release)
        n = int(math.ceil(c.release / c.push_speed / c.time_step)) + 1
        for _ in range(n):
            self._call(p.stepSimulation)
            if callback is not None:
                callback(self)
        return n + self._settle(callback)

    def _settle(self, callback=None) -> int:
        """Step until the object rests (quasi-static end of a push); returns the steps."""
        c = self.cfg
        n_max = int(math.ceil(c.settle_time / c.time_step))
        cid, obj, vmax = self.cid, self.obj, c.settle_speed
        for n in range(1, n_max + 1):
            p.stepSimulation(physicsClientId=cid)
            if callback is not None:
                callback(self)
            v, w = p.getBaseVelocity(obj, physicsClientId=cid)
            if math.hypot(v[0], v[1]) < vmax and abs(w[2]) * 0.05 < vmax:
                return n
        return n_max

    # ---- camera ----------------------------------------------------------------------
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
        view = self._call(p.computeViewMatrix, eye, [tx, ty, 0.0], [0, 1, 0])
        aspect = c.image_width / c.image_height
        proj = self._call(p.computeProjectionMatrixFOV, c.camera_fov, aspect, c.near, c.far)
        f = (c.image_height / 2) / math.tan(math.radians(c.camera_fov) / 2)
        # principal point measured on TinyRenderer images (tests/test_sim.py): it samples
        # pixels at integer positions and flips rows, so (W/2, H/2 - 1), not the
        # ((W-1)/2, (H-1)/2) of an ideal pixel-centre camera
        k = np.array([[f, 0, c.image_width / 2], [0, f, c.image_height / 2 - 1], [0, 0, 1]])
        gl_T_world = np.array(view).reshape(4, 4).T  # pybullet matrices are column-major
        cam_T = np.linalg.inv(gl_T_world) @ np.diag([1.0, -1.0, -1.0, 1.0])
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
        w, h, rgba, zbuf, seg = self._call(p.getCameraImage, c.image_width, c.image_height,
                                           view, proj, renderer=p.ER_TINY_RENDERER, **light)
        rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3].copy()
        zbuf = np.asarray(zbuf, np.float64).reshape(h, w)
        # OpenGL depth buffer in [0, 1] -> metric z of the eye frame
        depth = (c.far * c.near / (c.far - (c.far - c.near) * zbuf)).astype(np.float32)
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
        rot, pivot = _rotation(c.camera_rot_error), np.array([*c.camera_target, 0.0])
        true_T = cam_T.copy()
        true_T[:3, :3] = rot @ cam_T[:3, :3]
        true_T[:3, 3] = pivot + rot @ (cam_T[:3, 3] - pivot) + np.asarray(c.camera_pos_error)
        gl_T_world = np.diag([1.0, -1.0, -1.0, 1.0]) @ np.linalg.inv(true_T)
        return gl_T_world.T.reshape(-1).tolist()  # column-major, as pybullet's

    def seed_render(self, *key: int) -> None:
        """Key the sensor noise of the following renders: render n after this call draws
        from SeedSequence([render_seed, *key, n]). Without a call the key is empty and n
        counts every render of the world; datagen keys each sample by (seed, index) so a
        sample's noise does not depend on the shard or a resume."""
        self._render_key = tuple(int(v) for v in key)
        self._render_count = 0


class _Frame:
    """A planar frame (origin, angle) in the world: poses and points in and out of it.

    Points turn by a matrix product, not `geometry.rotate`: BLAS fuses its multiply-adds,
    so the two differ in the last bit, and the recorded pushes came from this one."""

    def __init__(self, origin: np.ndarray, angle: float):
        self.o, self.a = np.asarray(origin, float), float(angle)
        c, s = math.cos(angle), math.sin(angle)
        self.rot = np.array([[c, -s], [s, c]])  # local -> world

    def point_to_world(self, pts) -> np.ndarray:
        return np.asarray(pts, float) @ self.rot.T + self.o

    def point_to_local(self, pts) -> np.ndarray:
        return (np.asarray(pts, float) - self.o) @ self.rot

    def dir_to_local(self, v) -> np.ndarray:
        return np.asarray(v, float) @ self.rot

    def to_world(self, pose) -> np.ndarray:
        return np.r_[self.point_to_world(pose[:2]), wrap(pose[2] + self.a)]

    def to_local(self, pose) -> np.ndarray:
        return np.r_[self.point_to_local(pose[:2]), wrap(pose[2] - self.a)]


def _rotation(rotvec) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis x angle, rad; Rodrigues)."""
    r = np.asarray(rotvec, float)
    a = float(np.linalg.norm(r))
    if a < 1e-15:
        return np.eye(3)
    k = r / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def _interp_pose(p0: np.ndarray, p1: np.ndarray, t0: float, t1: float, t: float) -> np.ndarray:
    """Pose at travel t between two steps (angles unwrapped)."""
    a = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
    dth = wrap(p1[2] - p0[2])
    return np.array([p0[0] + a * (p1[0] - p0[0]), p0[1] + a * (p1[1] - p0[1]), p0[2] + a * dth])
