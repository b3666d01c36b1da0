"""Independent oracles of the tests (and the benchmarks): reference dynamics, generated robots,
the cvodes reference of the sampled-data loop, the Pinocchio and SciPy baselines."""
