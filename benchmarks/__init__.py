"""Benchmarks of casadi-manip against Pinocchio and SciPy baselines (extra ``bench``)."""
