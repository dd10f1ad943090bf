# Centre of mass sampled uniformly inside the outline, per trial from its seed
name: random
