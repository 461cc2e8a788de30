"""Controller tuning: the search space, the objective on the amplitude-aware loop, the search, the
simulated verification and the configuration overlay of the result."""
