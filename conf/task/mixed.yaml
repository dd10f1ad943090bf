# Translate by 10 cm and rotate by 0.35 rad (20 deg).
name: mixed
translation: [0.10, 0.0]
rotation: 0.35
max_steps: 30
