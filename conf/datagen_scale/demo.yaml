# @package _global_
# Demo dataset: a few hundred samples (minutes on 2 cores).
n_train: 200
n_val: 50
n_test: 50
