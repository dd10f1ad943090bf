# Translate by 20 cm without changing the orientation (paper, simulation experiments).
name: translation
translation: [0.20, 0.0]  # world frame, metres
rotation: 0.0  # radians
max_steps: 30
