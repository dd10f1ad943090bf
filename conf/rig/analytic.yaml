# The analytical world: the object advances by the rollout model in fine substeps.
name: analytic
substep: 0.001
clearance: 0.0
pusher_radius: 0.0047
push_speed: 0.02
