# Goal region: success within pos metres and rot_deg degrees
name: small
pos: 0.0075
rot_deg: 5.0
