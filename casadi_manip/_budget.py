"""Up-front resource checks: refuse work whose memory would not fit before doing any of it.

Every function that allocates in proportion to a user's argument (a time step, a number
of runs, a horizon) estimates the bytes first and calls :func:`check_memory`, which
refuses with a ``ValueError`` naming the argument and the memory it would need.
"""

from __future__ import annotations

import os

__all__ = ["MEMORY_FRACTION", "available_memory", "check_memory", "format_bytes"]

#: The share of the available memory one request may take.
MEMORY_FRACTION = 0.5


def available_memory() -> int | None:
    """Bytes of memory available (Linux ``MemAvailable``, else free pages), or None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human figure: ``'3.2 GB'``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} B"


def check_memory(nbytes: float, argument: str, hint: str = "") -> float:
    """Return ``nbytes`` if it fits in :data:`MEMORY_FRACTION` of the available memory,
    else raise ``ValueError``: "``argument`` would need about X of memory, more than
    half the Y available" (plus ``hint``, e.g. what to change).

    ``argument`` names what the user set, e.g. ``"dt=1e-09 (with t_final=1)"`` or
    ``"--runs 100000000"``.  Unknown available memory accepts anything below 1 TB.
    """
    avail = available_memory()
    limit = 1e12 if avail is None else MEMORY_FRACTION * avail
    if not nbytes <= limit:
        have = "" if avail is None else f", more than half the {format_bytes(avail)} available"
        raise ValueError(
            f"{argument} would need about {format_bytes(nbytes)} of memory{have}{'; ' + hint if hint else ''}"
        )
    return nbytes
