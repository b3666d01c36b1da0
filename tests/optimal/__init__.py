"""Tests of casadi_manip.optimal."""
