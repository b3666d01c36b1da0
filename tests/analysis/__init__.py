"""Tests of casadi_manip.analysis."""
