# The state as an external tracker gives it on a real rig (the paper's real-robot
# affordance experiment): pose = the rig's pose sensor (true pose + the tracker's noise,
# rig.pose_sensor: 0.5 mm, 0.3 deg on rig=sim_real), the object known (COM from its mass
# data), l the uniform-pressure value, mu the nominal one below. No perception.
_target_: pushaff.agent.build.tracker_estimator
name: tracker
mu: ${object_params.mu_pusher}
