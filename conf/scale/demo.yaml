# @package _global_
# Demo scale: a few trials per object x task, minutes on 2 cores.
trials: 6
