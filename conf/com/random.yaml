# Centre of mass sampled uniformly inside the outline, per trial from its seed
name: random
margin: 0.004    # m: uniform inside the outline shrunk by this (COMs at the edge tip over)
