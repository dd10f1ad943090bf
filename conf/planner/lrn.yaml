# Learned affordances (pushaff.learned_affordance); checkpoint null: the committed one
method: lrn
checkpoint: null
