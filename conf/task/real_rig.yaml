# The real-rig protocol: 12 cm translation and 46 deg rotation in at most 20 steps.
name: real_rig
translation: [0.12, 0.0]
rotation: 0.80285  # 46 deg
max_steps: 20
