"""Tests of casadi_manip.model."""
