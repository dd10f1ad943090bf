# @package _global_
# Paper scale: 60 trials per object x task (20 initial orientations x 3 seeds).
trials: 60
