# Perception with the simulator's ground-truth mask instead of the segmentation CNN and the
# outline traced from the top-down mask instead of the shape CNN (isolates the geometry:
# pose from mask + depth, orientation matching, outline extraction). Needs rig=sim.
_target_: pushaff.perception.pipeline.build_perception
name: oracle
segmentation: null
shape: null
size: 100             # top-down view, pixels (pushaff.perception.config.PerceptionConfig)
extent: 0.2           # m
min_pixels: 20
coarse_step_deg: 4.0
symmetry_tol: 0.05     # minima within best + tol (area fraction) count as symmetric
pos_std: 0.0005         # m: observation noise the EKF assumes for perceived poses
rot_std_deg: 0.5
track_every: 0.01      # m between frames during a push of a symmetric object (0: off), at most;
track_spin_deg: 40.0   # less where a spin this fast (deg per cm) turns it by a third of its
                       # symmetry angle between frames (hexagon: every 5 mm)
