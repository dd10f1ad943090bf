# The Push-Net paper's goal region
name: large
pos: 0.05
rot_deg: 10.0
