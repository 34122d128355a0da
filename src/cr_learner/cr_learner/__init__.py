"""One robot's learner: gradient-descent Sarsa(lambda) over a normalized RBF network with macro actions (options)."""
