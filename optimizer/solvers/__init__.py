"""The solution methods and their parts: collocation (CasADi + IPOPT), SLSQP shooting over
the exact simulator, the stationary Lyapunov NLP, the method protocol (:mod:`.methods`)
and the search around them (global phase, front seeds, back-off, lockstep, Sobol).

Each returns a :class:`.solution.Solution`; none verifies or decides a status.
"""
