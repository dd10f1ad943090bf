# Learned affordances (pushaff.planning.learned); checkpoint null: the committed one
# _target_: the planner's builder; a contact-reasoning planner is a contact proposal
# (eq1 | random | geometric) x a push optimiser (rollout | direct) on an affordance model
# (analytic | learned)
_target_: pushaff.agent.build.contact_reasoning_planner
method: lrn
proposal: eq1
optimiser: rollout
affordance: learned
checkpoint: null
# onnxruntime: exported once per machine and cached as perception's nets are (~/.cache/pushaff);
# the check set's lrn trials the same as torch's (docs/results/performance.md)
runtime: onnxruntime   # what runs the net: onnxruntime (last bits differ) | torch (the reference bits)
