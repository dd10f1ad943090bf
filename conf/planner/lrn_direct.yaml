# Learned affordances (pushaff.planning.learned); checkpoint null: the committed one
# _target_: the planner's builder; a contact-reasoning planner is a contact proposal
# (eq1 | random | geometric) x a push optimiser (rollout | direct) on an affordance model
# (analytic | learned)
_target_: pushaff.agent.build.contact_reasoning_planner
method: lrn_direct
proposal: eq1
optimiser: direct
affordance: learned
checkpoint: null
# onnxruntime: exported once per machine and cached as perception's nets are (~/.cache/pushaff);
# torch here: the direct optimiser carries the last bits into its pushes (docs/results/performance.md)
runtime: torch   # what runs the net: torch (the reference bits) | onnxruntime (last bits differ)
