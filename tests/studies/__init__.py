"""Tests of casadi_manip.studies."""
