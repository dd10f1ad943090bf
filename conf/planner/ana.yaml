# Contact proposal + push optimisation variant (pushaff.planning.planner)
# _target_: the planner's builder; a contact-reasoning planner is a contact proposal
# (eq1 | random | geometric) x a push optimiser (rollout | direct) on an affordance model
# (analytic | learned)
_target_: pushaff.agent.build.contact_reasoning_planner
method: ana
proposal: eq1
optimiser: rollout
affordance: analytic
