"""engine_gimbal.sim.robust: robustness studies by Monte Carlo over the parameter registry.

tolerances (the tolerance file: a distribution or corners per registered parameter, truncated to its
plausible range) . design (scrambled Sobol samples in randomized replicates, the corners, a Saltelli
design) . evaluate (one sample's plant by the linear route, the balanced loop or simulated sweeps) .
statistics (pass probability with its interval, rank correlations, variance-based indices, percentile
bands) . study (the run folder: a table written as samples finish, resumed after an interruption).
"""
