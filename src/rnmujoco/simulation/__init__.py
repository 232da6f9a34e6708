"""Simulation: the paper's cases (scenarios), the compiled closed loop, batches of loops."""
