"""The paper's studies: Section 4 scenarios and ``reproduce``, firing recoil, the Monte Carlo."""
