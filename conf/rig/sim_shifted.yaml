# The sim rig with another look: a domain-shifted camera for testing the fine-tuning of
# the segmentation CNN (the paper fine-tuned it on real images). Physics are the sim rig's;
# only rendering changes (rig.world: SimConfig's appearance and sensor-model fields):
# a wood-textured table of another colour, a warm light from another direction with
# shadows, D415-like depth (noise ~3 mm std at the 1.5 m table, ~2 % holes in blobs,
# holes at object edges, 1 mm steps) and slight rgb noise with a darker exposure.
#   python -m datagen rig@sim=sim_shifted datagen_scale=domain_shift   # images only
defaults:
  - sim
  - _self_

world:
  table_rgba: [0.72, 0.6, 0.44, 1.0]
  table_texture: noise
  light_direction: [-0.8, 0.5, 1.0]
  light_color: [1.0, 0.9, 0.75]
  light_ambient: 0.5
  light_diffuse: 0.45
  light_specular: 0.1
  shadow: true
  depth_noise_std: 0.0013     # m at 1 m: 2.9 mm at 1.5 m (std grows with z^2)
  depth_hole_rate: 0.02
  depth_edge_holes: 0.5       # half the pixels at depth jumps > depth_edge_step (5 mm)
  depth_quantisation: 0.001
  rgb_noise_std: 0.02         # of full scale (~5 levels)
  rgb_gain: 0.9
  render_seed: 1
