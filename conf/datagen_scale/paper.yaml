# @package _global_
# Paper dataset: 15,000 samples of the 18 training objects (train + val) plus a test
# split on the 3 test objects (about 2.3 h on 2 cores at ~90 pushes/s per core).
n_train: 13500
n_val: 1500
n_test: 1500
