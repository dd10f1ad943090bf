"""The pybullet simulator: the only package that imports pybullet.

`world` holds `SimConfig`, `SimPushResult` and `SimWorld` (table, object, pusher, camera in
a private DIRECT client: loading and stepping), which takes its pusher and pushes from
`pusher` and its table, camera and images from `render`; `bodies` turns an outline into
collision prisms, support feet and URDF text (pure numpy); `camera` holds the
rendering-side sensor models and the table texture (pure numpy); `probes` measures a
loaded world's friction (tests, benchmarks). The outline helpers these build on live in
`pushaff.objects.polygon`; why the world is built so: docs/reference/simulator.md.
"""

from pushaff.sim.bodies import (
    base_feet,
    centre_feet,
    clip_halfplane,
    convex_decomposition,
    convex_hull,
    convex_pieces,
    extrusion_obj,
    farthest_points,
    hull_foot_sites,
    kmeans,
    limit_surface_ratio,
    pressure_limit_surface_ratio,
    prism_obj,
    shrink_piece,
    slab_inertia,
    spread_feet,
    support_feet,
    support_margin,
)
from pushaff.sim.camera import depth_sensor_model, rgb_sensor_model, table_texture, write_png
from pushaff.sim.probes import friction_torque_ratio, sliding_friction_ratio
from pushaff.sim.world import SimConfig, SimPushResult, SimWorld

__all__ = [
    "SimConfig", "SimPushResult", "SimWorld",
    "base_feet", "centre_feet", "clip_halfplane", "convex_decomposition", "convex_hull",
    "convex_pieces", "depth_sensor_model", "extrusion_obj", "farthest_points",
    "friction_torque_ratio", "hull_foot_sites", "kmeans", "limit_surface_ratio",
    "pressure_limit_surface_ratio", "prism_obj", "rgb_sensor_model", "shrink_piece",
    "slab_inertia", "sliding_friction_ratio",
    "spread_feet", "support_feet", "support_margin", "table_texture",
    "write_png",
]
