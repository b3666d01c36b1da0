"""Output folders written all or nothing: no partial output is left behind by a failure."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["output_folder"]


@contextlib.contextmanager
def output_folder(out: str | Path) -> Iterator[Path]:
    """Yield a private temporary folder beside ``out``; on success move its files into
    ``out`` (created if needed, other files there kept), on failure delete it.

    Raises ``ValueError`` naming the folder when it cannot be created or written.
    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    except OSError as exc:
        raise ValueError(f"cannot write to output folder {out}: {exc.strerror}") from None
    try:
        yield tmp
        for item in tmp.iterdir():
            target = out / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            item.replace(target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
