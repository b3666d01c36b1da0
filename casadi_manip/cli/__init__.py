"""The ``casadi-manip`` command line."""

from .main import main

__all__ = ["main"]
