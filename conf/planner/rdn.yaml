# Contact proposal + push optimisation variant (pushaff.planning.planner)
# kind: the planner builder (pushaff.planning.planner.PLANNERS); a contact-reasoning planner is a
# contact proposal (eq1 | random | geometric) x a push optimiser (rollout | direct) on an
# affordance model (analytic | learned)
kind: contact_reasoning
method: rdn
proposal: random
optimiser: rollout
affordance: analytic
