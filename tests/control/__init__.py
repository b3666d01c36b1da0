"""Tests of casadi_manip.control."""
