"""Tests of the paper's robot (casadi_manip.paper): kinematics, Lagrangian, Table 2, Section 4."""
