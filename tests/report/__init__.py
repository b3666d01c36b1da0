"""Tests of casadi_manip.report."""
