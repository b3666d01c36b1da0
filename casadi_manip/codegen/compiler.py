"""The system C compiler: find it, compile into a disk cache safely, load the result."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

__all__ = [
    "STRICT_FLAGS",
    "CompilationError",
    "CompilerNotFoundError",
    "build_shared",
    "cache_dir",
    "compiler_id",
    "find_compiler",
]

#: Flags of every build: optimised, position independent, no warning tolerated but unused
#: parameters (CasADi's functions take ``iw``, ``w`` and ``mem`` whether or not they use them).
STRICT_FLAGS = ("-O3", "-fPIC", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter")


class CompilerNotFoundError(ValueError):
    """No C compiler on this machine."""


class CompilationError(RuntimeError):
    """The C compiler rejected the generated code; the message carries its output."""


def find_compiler() -> str:
    """The C compiler: ``$CC`` if set, else ``cc``; ``CompilerNotFoundError`` if absent."""
    cc = os.environ.get("CC", "cc")
    path = shutil.which(cc)
    if path is None:
        raise CompilerNotFoundError(
            f"no C compiler found ({cc!r} is not on the PATH): install one, for example "
            "'apt-get install gcc' on Debian or Ubuntu, or set CC to its path")
    return path


def compiler_id(cc: str) -> str:
    """The compiler's path and the first line of ``cc --version`` (part of every cache key)."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30, check=False).stdout
    except OSError as exc:
        raise CompilerNotFoundError(f"the C compiler {cc!r} cannot be run: {exc}") from None
    return f"{cc} {out.splitlines()[0] if out else ''}"


def cache_dir() -> Path:
    """``$CASADI_MANIP_CACHE``, else ``$XDG_CACHE_HOME/casadi-manip``, else ``~/.cache/casadi-manip``."""
    if os.environ.get("CASADI_MANIP_CACHE"):
        return Path(os.environ["CASADI_MANIP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "casadi-manip"


def build_shared(stem: str, key: str, write_sources: Callable[[Path], list[Path]],
                 flags: tuple[str, ...] = STRICT_FLAGS, extra: tuple[str, ...] = ()) -> Path:
    """Compile into a cached shared library ``<cache>/<stem>-<key>.so``; return its path.

    ``write_sources(folder)`` writes the sources into ``folder`` and returns the
    ``.c`` files to compile; it runs only when the library is not cached.  ``key``
    must already cover the sources, the compiler and the flags.  A build writes into
    a private temporary folder and renames the result into place, so two processes
    building the same library at once both end with a complete file.
    """
    cc = find_compiler()
    target = cache_dir() / f"{stem}-{key[:24]}.so"
    if target.exists():
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the compilation cache {target.parent}: {exc.strerror}; "
                         "set CASADI_MANIP_CACHE to a writable folder") from None
    with tempfile.TemporaryDirectory(prefix=f"{stem}-", dir=target.parent) as tmp:
        c_files = [str(p) for p in write_sources(Path(tmp))]
        out = Path(tmp, "lib.so")
        cmd = [cc, *flags, "-shared", *c_files, "-o", str(out), *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise CompilationError(f"{' '.join(cmd)} failed:\n{proc.stderr[-4000:]}")
        os.replace(out, target)
    return target


def load_cached(stem: str, key: str, write_sources: Callable[[Path], list[Path]], load: Callable[[Path], T],
                flags: tuple[str, ...] = STRICT_FLAGS, extra: tuple[str, ...] = ()) -> T:
    """:func:`build_shared`, then ``load(path)``; a cached library that does not load
    (truncated, corrupted, or built for another machine) is deleted and rebuilt once."""
    path = build_shared(stem, key, write_sources, flags, extra)
    try:
        return load(path)
    except (ImportError, OSError, RuntimeError) as first:
        path.unlink(missing_ok=True)
        path = build_shared(stem, key, write_sources, flags, extra)
        try:
            return load(path)
        except (ImportError, OSError, RuntimeError) as exc:
            raise CompilationError(f"{path} was rebuilt after it failed to load ({first}) but still does not "
                                   f"load: {exc}") from None
