"""Tests of the command line (casadi_manip.cli) and its progress output."""
