"""Tests of casadi_manip.simulate."""
