"""Argument types shared by every command of the command line."""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["_floats"]


def _floats(n: int, name: str):
    def parse(text: str) -> list[float]:
        parts = text.replace(",", " ").split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {n} numbers, got {text!r}") from None
        if len(values) != n or not all(np.isfinite(values)):
            raise argparse.ArgumentTypeError(f"{name} must be {n} finite numbers, got {text!r}")
        return values

    return parse
