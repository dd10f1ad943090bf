# @package _global_
# No live view: episodes are only recorded (record=true) to MCAP files.
viz:
  name: none
