# Push-Net (pushaff.pushnet.planner): 1000 sampled pushes per step on the learned net;
# checkpoint null: pushaff/assets/checkpoints/pushnet.pt (a smoke-test net: docs/pushnet.md)
kind: pushnet
method: pushnet
checkpoint: null
candidates: 1000
subgoal_pos: 0.05      # m, sub-goal translation step (the paper: 5 cm)
subgoal_rot_deg: 10.0  # sub-goal rotation step (the paper: 10 deg)
