# Rotate by 0.5 rad (28.6 deg) without changing the position.
name: rotation
translation: [0.0, 0.0]
rotation: 0.5
max_steps: 30
