# Contact proposal + push optimisation variant (pushaff.planning)
method: ana
