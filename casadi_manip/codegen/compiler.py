"""The system C compiler: find it, compile into a disk cache safely, load the result.

The compilation cache
---------------------
A build is ``<cache>/<stem>-<key>.so`` (:func:`cache_dir`; ``key`` covers the sources, the
compiler and the flags) next to its SHA-256 digest ``<stem>-<key>.sha256`` (the format of
``sha256sum``), both written when the library is built and renamed into place, the library
first.  Whatever sits at these predictable names is distrusted:

* **verified before it is loaded.**  :func:`load_cached` reads the library into memory,
  hashes those bytes and compares them with the digest.  A library that is truncated,
  altered (even keeping its size), replaced by another one, a symbolic link, or that has no
  digest is deleted and rebuilt; it is never loaded.
* **loaded from the bytes that were hashed.**  The verified bytes are written to a private
  copy (a new owner-only folder inside the cache, removed as soon as the library is
  loaded), and that copy is loaded.  A file swapped or rewritten at the cache's name between
  the check and the load therefore cannot be run.  (Loading ``/proc/self/fd/N`` instead
  would avoid the copy but is Linux-only, and the dynamic loader matches libraries by that
  name, which the next library opened on the same descriptor number reuses.)  The copy and
  the hash cost about 1.5 ms per MB of library (a robot's fast module is about 0.3 MB).
* **kept private.**  The cache folder is created owner-only (mode ``0o700``); a folder or a
  cached file that belongs to another user or that other users can write to (group or
  other write bit) is refused with a ``ValueError`` naming it and the fix.

Builds are safe to run concurrently: each compiles in a private temporary folder, and the
check-delete-build-install sequence of one library runs under an exclusive lock on
``<stem>-<key>.lock`` (``flock``), so two processes building it at once both end with the
complete library and its matching digest (the second finds the first's build).
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import os
import re
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

from .._output import process_alive

try:
    import fcntl
except ImportError:  # not POSIX: no lock (concurrent builds still end with a complete file)
    fcntl = None

T = TypeVar("T")

__all__ = [
    "STRICT_FLAGS",
    "CompilationError",
    "CompilerNotFoundError",
    "build_shared",
    "cache_dir",
    "compiler_id",
    "file_digest",
    "find_compiler",
    "load_cached",
]

#: Flags of every build: optimised, position independent, no warning tolerated but unused
#: parameters (CasADi's functions take ``iw``, ``w`` and ``mem`` whether or not they use them).
STRICT_FLAGS = ("-O3", "-fPIC", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter")

#: Mode of the cache folder it creates, and of every file it writes: owner only.
_FOLDER_MODE, _FILE_MODE = 0o700, 0o600
#: Permission bits that let other users change a file or a folder's entries.
_OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH
_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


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
            "'apt-get install gcc' on Debian or Ubuntu, or set CC to its path"
        )
    return path


def compiler_id(cc: str) -> str:
    """The compiler's path and the first line of ``cc --version`` (part of every cache key)."""
    try:
        out = subprocess.run(
            [cc, "--version"], capture_output=True, text=True, timeout=30, check=False
        ).stdout
    except OSError as exc:
        raise CompilerNotFoundError(f"the C compiler {cc!r} cannot be run: {exc}") from None
    return f"{cc} {out.splitlines()[0] if out else ''}"


def cache_dir() -> Path:
    """``$CASADI_MANIP_CACHE``, else ``$XDG_CACHE_HOME/casadi-manip``, else ``~/.cache/casadi-manip``."""
    if os.environ.get("CASADI_MANIP_CACHE"):
        return Path(os.environ["CASADI_MANIP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "casadi-manip"


def file_digest(data: bytes) -> str:
    """The SHA-256 digest of ``data`` as 64 hexadecimal digits (what the cache records)."""
    return hashlib.sha256(data).hexdigest()


# ------------------------------------------------------------------ permissions
def _check_private(st: os.stat_result, path: Path, what: str, fix: str) -> None:
    """``ValueError`` if ``st`` (of ``path``) belongs to another user or others may write it."""
    if not hasattr(os, "geteuid"):
        return
    uid = os.geteuid()
    if st.st_uid != uid:
        raise ValueError(
            f"{what} {path} belongs to another user (uid {st.st_uid}, you are {uid}), who could "
            f"replace the code it runs: {fix}"
        )
    if st.st_mode & _OTHERS_WRITE:
        raise ValueError(
            f"{what} {path} can be written by other users (mode {stat.S_IMODE(st.st_mode):o}), who "
            f"could replace the code it runs: {fix}"
        )


def _cache_folder() -> Path:
    """:func:`cache_dir`, created owner-only (``0o700``) if absent; refused if not private or
    not writable."""
    folder = cache_dir()
    try:
        folder.mkdir(mode=_FOLDER_MODE, parents=True, exist_ok=True)
        st = os.stat(folder)
    except OSError as exc:
        raise ValueError(
            f"cannot create the compilation cache {folder}: {exc.strerror}; "
            "set CASADI_MANIP_CACHE to a writable folder"
        ) from None
    if not stat.S_ISDIR(st.st_mode):
        raise ValueError(
            f"the compilation cache {folder} is not a folder; set CASADI_MANIP_CACHE to a folder"
        )
    _check_private(
        st,
        folder,
        "the compilation cache folder",
        f"run 'chmod 700 {folder}' if it is yours, or set CASADI_MANIP_CACHE to a folder of your own",
    )
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(
            f"the compilation cache folder {folder} is not writable (a read-only folder or file system): "
            "compiled models are built, verified and loaded there; set CASADI_MANIP_CACHE to a "
            "folder you can write"
        )
    return folder


def _read_private(path: Path) -> bytes | None:
    """The bytes of the regular file ``path``, or None if it is absent, a symbolic link or
    not a regular file; ``ValueError`` if another user owns it or may write it."""
    try:
        fd = os.open(path, _OPEN_FLAGS)
    except OSError:  # absent, a symbolic link (O_NOFOLLOW), unreadable
        return None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            return None
        _check_private(
            st,
            path,
            "the cached file",
            f"delete it (it is rebuilt) or run 'chmod go-w {path}' if it is yours",
        )
        return f.read()


# ------------------------------------------------------------------ the cache entries
def _digest_path(target: Path) -> Path:
    return target.with_suffix(".sha256")


def _verified(target: Path) -> bytes | None:
    """The bytes of ``target`` if its recorded digest matches them, else None."""
    record = _read_private(_digest_path(target))
    if record is None:
        return None
    data = _read_private(target)
    if data is None:
        return None
    recorded = record.split(b" ", 1)[0].strip()
    return data if hmac.compare_digest(recorded, file_digest(data).encode()) else None


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


def _write_private(path: Path, data: bytes) -> None:
    """Create ``path`` (which must not exist) owner-only and write ``data``."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), _FILE_MODE)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


@contextlib.contextmanager
def _locked(target: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``<target>.lock`` (none where ``fcntl`` is missing)."""
    if fcntl is None:
        yield
        return
    fd = os.open(
        target.with_suffix(".lock"),
        os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0),
        _FILE_MODE,
    )
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _compile(
    target: Path,
    cc: str,
    write_sources: Callable[[Path], list[Path]],
    flags: tuple[str, ...],
    extra: tuple[str, ...],
) -> bytes:
    """Compile in a private temporary folder, install the library then its digest; its bytes."""
    with tempfile.TemporaryDirectory(prefix=f"{target.stem}-", dir=target.parent) as tmp:
        c_files = [str(p) for p in write_sources(Path(tmp))]
        out = Path(tmp, "lib.so")
        cmd = [cc, *flags, "-shared", *c_files, "-o", str(out), *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise CompilationError(f"{' '.join(cmd)} failed:\n{proc.stderr[-4000:]}")
        os.chmod(out, _FILE_MODE)
        data = out.read_bytes()
        record = Path(tmp, "lib.sha256")
        _write_private(record, f"{file_digest(data)}  {target.name}\n".encode())
        os.replace(out, target)
        os.replace(record, _digest_path(target))
    return data


def _library(
    stem: str,
    key: str,
    write_sources: Callable[[Path], list[Path]],
    flags: tuple[str, ...],
    extra: tuple[str, ...],
    stale: bytes | None = None,
) -> tuple[Path, bytes]:
    """``(path, bytes)`` of the verified library, built if it is missing, fails its digest, or
    is ``stale`` (bytes that were verified but did not load)."""
    cc = find_compiler()
    target = _cache_folder() / f"{stem}-{key[:24]}.so"
    data = _verified(target) if stale is None else None
    if data is not None:
        return target, data
    with _locked(target):  # check again: another process may just have built it
        data = _verified(target)
        if data is not None and data != stale:
            return target, data
        _remove(target)
        _remove(_digest_path(target))
        return target, _compile(target, cc, write_sources, flags, extra)


def _clean_stale_loads(cache: Path) -> None:
    """Remove the private load folders ``.load-<pid>-*`` of processes that no longer run
    (a process killed while loading leaves its folder behind)."""
    try:
        entries = list(os.scandir(cache))
    except OSError:
        return
    for entry in entries:
        match = re.fullmatch(r"\.load-(\d+)-\w+", entry.name)
        if match and not process_alive(int(match[1])):
            shutil.rmtree(entry.path, ignore_errors=True)


def _load_copy(target: Path, data: bytes, load: Callable[[Path], T]) -> T:
    """``load`` a private copy of ``data`` (the verified bytes), removed once loaded."""
    _clean_stale_loads(target.parent)
    folder = tempfile.mkdtemp(prefix=f".load-{os.getpid()}-", dir=target.parent)
    try:
        copy = Path(folder, target.name)
        _write_private(copy, data)
        return load(copy)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def build_shared(
    stem: str,
    key: str,
    write_sources: Callable[[Path], list[Path]],
    flags: tuple[str, ...] = STRICT_FLAGS,
    extra: tuple[str, ...] = (),
) -> Path:
    """Compile into a cached shared library ``<cache>/<stem>-<key>.so``; return its path.

    ``write_sources(folder)`` writes the sources into ``folder`` and returns the
    ``.c`` files to compile; it runs only when the library is not cached, or fails its
    digest (see the module docstring).  ``key`` must already cover the sources, the
    compiler and the flags.  The path is verified when returned; to load the library use
    :func:`load_cached`, which loads the bytes it verified.
    """
    return _library(stem, key, write_sources, flags, extra)[0]


def load_cached(
    stem: str,
    key: str,
    write_sources: Callable[[Path], list[Path]],
    load: Callable[[Path], T],
    flags: tuple[str, ...] = STRICT_FLAGS,
    extra: tuple[str, ...] = (),
) -> T:
    """The cached library (:func:`build_shared`) verified against its digest, then
    ``load(path)`` on a private copy of the verified bytes.  A library that does not
    match its digest is never loaded but rebuilt; one that matches but does not load
    (built for another machine) is rebuilt once."""
    target, data = _library(stem, key, write_sources, flags, extra)
    try:
        return _load_copy(target, data, load)
    except (ImportError, OSError, RuntimeError) as first:
        target, data = _library(stem, key, write_sources, flags, extra, stale=data)
        try:
            return _load_copy(target, data, load)
        except (ImportError, OSError, RuntimeError) as exc:
            raise CompilationError(
                f"{target} was rebuilt after it failed to load ({first}) but still does not load: {exc}"
            ) from None
