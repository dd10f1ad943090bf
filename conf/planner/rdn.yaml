# Contact proposal + push optimisation variant (pushaff.planning)
# kind: the planner builder (pushaff.planning.PLANNERS); a contact-reasoning planner is a
# contact proposal (eq1 | random | geometric) x a push optimiser (rollout | direct) on an
# affordance model (analytic | learned)
kind: contact_reasoning
method: rdn
proposal: random
optimiser: rollout
affordance: analytic
