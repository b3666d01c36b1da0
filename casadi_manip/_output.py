"""Output written all or nothing: a folder swapped in whole, a file replaced whole.

An output folder is the result of one run.  :func:`output_folder` yields a private
temporary sibling, ``.{name}.tmp-{pid}-{random}``, for the run to write into; when the run
is complete, that folder is exchanged with the target in one step (Linux
``renameat2(RENAME_EXCHANGE)``), or renamed into place when the target does not exist,
and the old content is deleted.  So at every instant the target is either the complete
old result or the complete new one, and a failing run (an exception, Ctrl-C) leaves the
target as it was and creates nothing: no empty folder, no missing parent.

**Files the new run does not write are gone.**  The folder is replaced, not merged: what
it held before (an older result, or a file put there by hand) does not survive a
successful run.  That is why :func:`check_output_folder` refuses a folder that holds the
current folder, the home folder, a mount point or one of the run's input files, and an
existing folder that holds a folder (a result of this package never does: such a folder
is something else, ``/tmp`` or a project, that a swap would wipe).

Where ``renameat2`` is not available (not Linux, a C library older than glibc 2.28, or a
file system that refuses ``RENAME_EXCHANGE``) the swap is two renames: the old folder
aside to ``.{name}.old-{pid}-{random}``, then the new one in, then the old one deleted.
Between those two system calls the target is absent for an instant; a process killed
right there leaves the old result aside, and the next run puts it back first.

A temporary left by a killed process (SIGKILL, a power cut) is deleted by the next run
into the same place: at its start, every ``.{name}.tmp-{pid}-*`` and ``.{name}.old-{pid}-*``
sibling whose process no longer runs is removed (an ``.old`` one is restored when the
target is missing).  Only the processes of this machine are visible: two machines must
not write the same output folder on a shared file system.  On a system without POSIX
signals (Windows) nothing is ever considered stale.

:func:`atomic_file` is the same for a single file: written beside it under a private
name, then ``os.replace``-d over it, so the file is never seen half written.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import functools
import os
import re
import secrets
import shutil
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

__all__ = ["atomic_file", "check_output_folder", "output_folder", "process_alive", "temporary_folder"]

#: Characters a private temporary adds to the name it shadows: ``.{name}.tmp-{pid}-{8 hex}``
#: with a pid of up to 10 digits.
_TEMP_EXTRA = len("..tmp--") + 10 + 8
_AT_FDCWD = -100
_RENAME_EXCHANGE = 2
#: ``renameat2`` errors meaning "not here": fall back to two renames.
_NO_EXCHANGE = {errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, getattr(errno, "ENOTSUP", errno.EOPNOTSUPP)}


# ------------------------------------------------------------------- checking
def _display(out) -> str:
    return repr(os.fspath(out)) if isinstance(out, (str, os.PathLike)) else repr(out)


def _existing_ancestor(path: Path) -> Path:
    """``path`` itself or its nearest ancestor that exists."""
    while not os.path.lexists(path) and path.parent != path:
        path = path.parent
    return path


def _holds(folder: Path, path: Path) -> bool:
    """Whether ``path`` is ``folder`` or lies inside it (both resolved)."""
    return path == folder or folder in path.parents


def _has_subfolder(path: Path) -> bool:
    try:
        with os.scandir(path) as entries:
            return any(entry.is_dir(follow_symlinks=False) for entry in entries)
    except OSError:
        return False


def _protected(path: Path) -> str | None:
    """Why ``path`` must not be replaced as a whole, or None."""
    for what, where in (("the current folder", Path.cwd), ("your home folder", Path.home)):
        try:
            place = where().resolve()
        except (OSError, RuntimeError, KeyError):  # no cwd any more, no HOME
            continue
        if _holds(path, place):
            return f"is {what} or holds it"
    if os.path.ismount(path):
        return "is a mount point"
    return None


def check_output_folder(out, option: str = "out", inputs: Iterable = ()) -> Path:
    """Check that ``out`` can be written as an output folder and return it resolved
    (absolute, symbolic links followed); ``ValueError`` naming ``option`` otherwise.

    Call it before any work.  Refused: anything but a ``str`` or ``os.PathLike``; the empty
    string (it would write into the current folder); a NUL character; a name too long for
    the private temporary beside it; an existing path that is not a folder; a folder whose
    nearest existing ancestor is not a writable folder; and, because the folder is replaced
    as a whole (see the module docstring), the current folder, the home folder or one that
    holds them, a mount point, an existing folder that holds a folder (not a result of
    this package, whose results are flat), and a folder that holds one of ``inputs`` (paths
    the run reads; ``None`` entries are skipped).  Nothing is created.
    """
    if isinstance(out, bytes) or not isinstance(out, (str, os.PathLike)):
        raise ValueError(
            f"{option} must be a folder path (str or Path), got {type(out).__name__} {out!r:.60}"
        )
    text = os.fspath(out)
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{option} must name a folder, got {_display(out)}")
    if "\0" in text:
        raise ValueError(f"{option} must not contain a NUL character, got {_display(out)}")
    path = Path(text).resolve()
    anchor = _existing_ancestor(path.parent)
    try:
        name_max = os.pathconf(anchor, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        name_max = 255
    if len(os.fsencode(path.name)) + _TEMP_EXTRA > name_max:
        raise ValueError(
            f"{option}: the folder name {path.name[:40]!r}... is too long (at most "
            f"{name_max - _TEMP_EXTRA} bytes, to leave room for the temporary written beside it)"
        )
    if os.path.lexists(path) and not path.is_dir():
        raise ValueError(f"{option} {text} exists and is not a folder")
    why = _protected(path)
    if why:
        raise ValueError(
            f"{option} {text} {why}: an output folder is replaced as a whole (whatever it held is "
            f"gone), so give a folder of its own, e.g. {os.path.join(text, 'results')}"
        )
    if path.is_dir() and _has_subfolder(path):
        raise ValueError(
            f"{option} {text} holds folders, so it is not an earlier result: an output folder is "
            "replaced as a whole (whatever it held is gone); give a new or empty folder"
        )
    for item in inputs:
        if item is not None and _holds(path, Path(os.fspath(item)).resolve()):
            raise ValueError(
                f"{option} {text} holds the input {os.fspath(item)}: an output folder is replaced "
                "as a whole, so give another folder"
            )
    if not anchor.is_dir() or not os.access(anchor, os.W_OK | os.X_OK):
        what = "not a folder" if not anchor.is_dir() else "not a writable folder"
        raise ValueError(f"cannot write to output folder {text} ({option}): {anchor} is {what}")
    return path


# ------------------------------------------------------------------ temporaries
def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine (always True where unknowable)."""
    if os.name != "posix" or pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: it runs, as another user
        return True
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


def _clean_stale(parent: Path, name: str, target: Path | None = None) -> None:
    """Delete the private temporaries of ``name`` in ``parent`` left by dead processes;
    an ``.old`` one (the fallback swap killed half way) goes back to ``target`` if that is
    missing."""
    pattern = re.compile(rf"\.{re.escape(name)}\.(tmp|old)-(\d+)-[0-9a-f]+")
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if not match or process_alive(int(match[2])):
            continue
        stale = Path(entry.path)
        if match[1] == "old" and target is not None and not os.path.lexists(target):
            with contextlib.suppress(OSError):  # the old result, put back; kept if it cannot be
                os.rename(stale, target)
            continue
        _remove(stale)


def _temp_path(parent: Path, name: str, kind: str = "tmp") -> Path:
    return parent / f".{name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}"


def _make_temp(parent: Path, name: str) -> Path:
    """Create and return a new private folder ``parent/.{name}.tmp-{pid}-{random}``."""
    while True:
        tmp = _temp_path(parent, name)
        try:
            os.mkdir(tmp)
            return tmp
        except FileExistsError:
            continue


@contextlib.contextmanager
def temporary_folder(parent: str | Path, name: str) -> Iterator[Path]:
    """A new private folder ``parent/.{name}.tmp-{pid}-{random}`` (stale ones of dead
    processes removed first), deleted with whatever it holds at the end."""
    parent = Path(parent)
    _clean_stale(parent, name)
    tmp = _make_temp(parent, name)
    try:
        yield tmp
    finally:
        _remove(tmp)


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a private path beside ``path`` to write; on success it replaces ``path`` in
    one ``os.replace`` (the file is never seen half written), on failure it is deleted."""
    path = Path(path)
    _clean_stale(path.parent, path.name)
    tmp = _temp_path(path.parent, path.name)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if os.path.lexists(tmp):
            _remove(tmp)


# ------------------------------------------------------------------- swapping
@functools.lru_cache(maxsize=1)
def _renameat2():
    """libc's ``renameat2``, or None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def _exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` atomically; False if this system cannot."""
    fn = _renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in _NO_EXCHANGE:
        return False
    raise OSError(err, os.strerror(err), str(b))


def _commit(tmp: Path, target: Path) -> None:
    """Put the complete folder ``tmp`` at ``target``; ``tmp`` is left holding the old
    content (or gone) for the caller to delete."""
    if not os.path.lexists(target):
        target.parent.mkdir(parents=True, exist_ok=True)  # only now: a failed run creates nothing
        try:
            os.rename(tmp, target)
            return
        except OSError as exc:
            if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise  # else another process put a folder there meanwhile: swap with it
    if not target.is_dir() or target.is_symlink():
        raise ValueError(f"cannot write to output folder {target}: it is no longer a folder")
    if _exchange(tmp, target):
        return
    aside = _temp_path(target.parent, target.name, "old")
    os.rename(target, aside)
    try:
        os.rename(tmp, target)  # between the two renames the target is absent (module docstring)
    except BaseException:
        os.rename(aside, target)
        raise
    _remove(aside)


@contextlib.contextmanager
def output_folder(out: str | Path, option: str = "out") -> Iterator[Path]:
    """Yield a private temporary folder beside ``out`` to write the whole result into;
    on success swap it in for ``out`` atomically, on failure delete it.

    ``out`` ends up holding exactly what the run wrote: **whatever it held before is
    gone** (the folder is replaced, not merged; see the module docstring).  A failing run
    leaves ``out`` as it was, and creates nothing if it did not exist.  ``out`` is checked
    first (:func:`check_output_folder`, ``ValueError`` naming ``option``), and stale
    temporaries of killed runs are removed.  An ``OSError`` inside the block that names no
    file (a full disk during a write) is given the name of ``out``.
    """
    target = check_output_folder(out, option)
    parent = _existing_ancestor(target.parent)
    _clean_stale(parent, target.name, target)
    try:
        tmp = _make_temp(parent, target.name)
    except OSError as exc:
        raise ValueError(
            f"cannot write to output folder {os.fspath(out)} ({option}): {exc.strerror}"
        ) from None
    try:
        yield tmp
        _commit(tmp, target)
    except OSError as exc:
        if exc.filename is None:
            raise OSError(exc.errno, exc.strerror or str(exc), os.fspath(out)) from exc
        raise
    finally:
        if os.path.lexists(tmp):
            _remove(tmp)  # the failed run's files, or the old content swapped out
