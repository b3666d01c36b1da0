"""Tests of casadi_manip.codegen."""
