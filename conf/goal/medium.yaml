name: medium
pos: 0.025
rot_deg: 7.5
