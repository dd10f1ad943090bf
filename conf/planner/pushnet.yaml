# Push-Net (pushaff.planning.pushnet.planner): 1000 sampled pushes per step on the learned net;
# checkpoint null: pushaff/assets/checkpoints/pushnet.pt (the net trained here: docs/guide/pushnet.md);
# or the authors' released push_net.pth.tar (GPL-3.0, kept outside the repository)
_target_: pushaff.planning.pushnet.planner.pushnet_planner
method: pushnet
checkpoint: null
candidates: 1000
subgoal_pos: 0.05      # m, sub-goal translation step (the paper: 5 cm)
subgoal_rot_deg: 10.0  # sub-goal rotation step (the paper: 10 deg)
px_size: null         # m per pixel of the 106 x 128 mask frame; null: 0.3 m / 42.4 px
inner: 0.9            # candidate pushes end inside the mask shrunk to this (released: 0.9)
ring: [1.4, 2.0]      # and start in the ring between the mask scaled by these (released)
