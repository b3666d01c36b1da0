"""The compilation cache distrusts what sits at its predictable file names (issue 12).

A library of the cache is loaded only if its bytes match the SHA-256 digest recorded when it
was built, and it is loaded from a private copy of the bytes that were hashed.  Here a tiny
library (one Function scaling its input by constants, which the C holds as constant data) is
built once into a pristine cache; each test copies that cache, damages the copy, and loads the
module in a subprocess, so that a SIGBUS or a segfault shows as a failed test.
"""

import hashlib
import os
import shutil
import signal
import stat
import struct
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler")

#: The constants: distinctive doubles, so that their bytes occur once in the library.
SCALE = (1.2345678901234567, -7.654321098765432, 3.0517578125e-05)
X = (1.0, 2.0, 3.0)
EXPECTED = [x * s for x, s in zip(X, SCALE, strict=False)]

_SCRIPT = f"""
import sys
import casadi as ca
from casadi_manip.codegen import compile_functions
x = ca.SX.sym("x", 3)
f = ca.Function("gh12_scale", [x], [x * ca.DM({SCALE!r})])
lib = compile_functions([f], "gh12")
print(repr(lib["gh12_scale"]({list(X)!r}).full().ravel().tolist()))
"""

# The same through the fast call path: a CPython extension, loaded by importlib (robot.compiled()'s path).
_FAST = f"""
import casadi as ca
from casadi_manip.codegen.fastcall import Method, build_fast_module
x = ca.SX.sym("x", 3)
mod = build_fast_module([Method(ca.Function("gh12_scale", [x], [x * ca.DM({SCALE!r})]), ("x",))], "gh12fast")
print(repr(mod.gh12_scale({list(X)!r}).tolist()))
"""
SCRIPTS = {"library": (_SCRIPT, "cm_gh12_*.so"), "fast module": (_FAST, "cm_gh12fast_*.so")}

# Load one library file directly, bypassing the cache: shows what running the damaged bytes would do.
_RAW = f"""
import sys
import casadi as ca
print(repr(ca.external("gh12_scale", sys.argv[1])({list(X)!r}).full().ravel().tolist()))
"""

_PLANTED_C = r"""
#include <stdio.h>
#include <stdlib.h>
__attribute__((constructor)) static void planted(void) {
  FILE* f = fopen(getenv("GH12_MARKER"), "w");
  if (f) { fputs("the planted library ran", f); fclose(f); }
}
"""


def _run(cache: Path, script: str = _SCRIPT, *args: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", script, *args],
        env=dict(os.environ, CASADI_MANIP_CACHE=str(cache), **env),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def _result(proc: subprocess.CompletedProcess) -> list[float]:
    assert proc.returncode == 0, (
        f"exit {proc.returncode} ({_signal_name(proc.returncode)}): {proc.stderr[-2000:]}"
    )
    return eval(proc.stdout.strip())  # a list of floats printed with repr


def _signal_name(code: int) -> str:
    return signal.Signals(-code).name if code < 0 else "no signal"


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    """A cache holding the library and the fast module, built once."""
    cache = tmp_path_factory.mktemp("pristine") / "cache"
    for script, _ in SCRIPTS.values():
        assert _result(_run(cache, script)) == pytest.approx(EXPECTED, rel=1e-15)
    return cache


@pytest.fixture
def cache(pristine, tmp_path) -> Path:
    """A copy of the pristine cache, for one test to damage."""
    return Path(shutil.copytree(pristine, tmp_path / "cache"))


def _library(cache: Path, pattern: str = "cm_gh12_*.so") -> Path:
    (lib,) = cache.glob(pattern)
    return lib


def _digest_matches(lib: Path) -> bool:
    recorded = lib.with_suffix(".sha256").read_text().split()[0]
    return recorded == hashlib.sha256(lib.read_bytes()).hexdigest()


@pytest.mark.parametrize("kind", list(SCRIPTS))
@pytest.mark.parametrize("fraction", [0.10, 0.50, 0.75])
def test_truncated_library_is_rebuilt_not_loaded(cache, fraction, kind):  # gh-12
    script, pattern = SCRIPTS[kind]
    lib = _library(cache, pattern)
    size = lib.stat().st_size
    with open(lib, "r+b") as f:
        f.truncate(int(fraction * size))
    proc = _run(cache, script)
    assert _result(proc) == pytest.approx(EXPECTED, rel=1e-15)  # exit 0, never SIGBUS
    assert lib.stat().st_size == size and _digest_matches(lib)  # rebuilt in place


def test_flipped_constant_byte_is_rebuilt_not_loaded(cache, tmp_path):  # gh-12
    lib = _library(cache)
    data = bytearray(lib.read_bytes())
    pattern = struct.pack("<d", SCALE[1])
    assert data.count(pattern) == 1  # the constant, in the library's constant data
    data[data.index(pattern) + 7] ^= 0x40  # the sign and exponent byte: -7.65 becomes -1.9e-77
    lib.write_bytes(bytes(data))
    assert len(data) == lib.stat().st_size
    # the damaged library loads and silently returns a wrong number ...
    tampered = tmp_path / "tampered.so"
    shutil.copy(lib, tampered)
    wrong = _result(_run(cache, _RAW, str(tampered)))
    assert wrong[1] != pytest.approx(EXPECTED[1], rel=1e-3)
    # ... so the cache must not load it
    assert _result(_run(cache)) == pytest.approx(EXPECTED, rel=1e-15)
    assert _digest_matches(lib) and struct.pack("<d", SCALE[1]) in lib.read_bytes()


@pytest.mark.parametrize("how", ["replaced", "symlink"])
def test_planted_library_is_rebuilt_not_run(cache, tmp_path, how):  # gh-12
    planted = tmp_path / "planted.so"
    source = tmp_path / "planted.c"
    source.write_text(_PLANTED_C)
    subprocess.run(
        [os.environ.get("CC", "cc"), "-shared", "-fPIC", str(source), "-o", str(planted)], check=True
    )
    marker = tmp_path / "marker"
    # the planted library runs its code as soon as it is loaded ...
    _run(cache, "import ctypes, sys; ctypes.CDLL(sys.argv[1])", str(planted), GH12_MARKER=str(marker))
    assert marker.read_text() == "the planted library ran"
    marker.unlink()
    lib = _library(cache)
    if how == "replaced":
        shutil.copy(planted, lib)
    else:
        lib.unlink()
        lib.symlink_to(planted)
    # ... so the cache must not load it
    assert _result(_run(cache, GH12_MARKER=str(marker))) == pytest.approx(EXPECTED, rel=1e-15)
    assert not marker.exists()
    assert not lib.is_symlink() and _digest_matches(lib)


def test_missing_digest_is_rebuilt(cache):  # gh-12
    lib = _library(cache)
    lib.with_suffix(".sha256").unlink()
    mtime = lib.stat().st_mtime_ns
    assert _result(_run(cache)) == pytest.approx(EXPECTED, rel=1e-15)
    assert lib.stat().st_mtime_ns != mtime and _digest_matches(lib)


def test_load_folder_of_a_killed_process_is_removed(cache):  # gh-12
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True
    ).stdout.strip()
    stale, alive = cache / f".load-{dead}-abc123", cache / f".load-{os.getpid()}-abc123"
    for folder in (stale, alive):
        folder.mkdir()
        (folder / "lib.so").write_bytes(b"partial copy")
    assert _result(_run(cache)) == pytest.approx(EXPECTED, rel=1e-15)
    assert not stale.exists() and alive.exists()  # a running process keeps its own


def test_cache_folder_and_files_are_owner_only(pristine):  # gh-12
    assert stat.S_IMODE(pristine.stat().st_mode) == 0o700
    for _, pattern in SCRIPTS.values():
        lib = _library(pristine, pattern)
        for path in (lib, lib.with_suffix(".sha256")):
            assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert not [p for p in pristine.iterdir() if p.is_dir()]  # no build or load copy left behind


def _load_in_process(cache: Path, monkeypatch):
    monkeypatch.setenv("CASADI_MANIP_CACHE", str(cache))
    namespace: dict = {}
    exec(_SCRIPT.replace("print(", "result = ("), namespace)  # noqa: S102 - the module script, run here
    return namespace["result"]


@pytest.mark.parametrize("mode", [0o770, 0o707, 0o1777])
def test_cache_folder_writable_by_others_is_refused(cache, monkeypatch, mode):  # gh-12
    cache.chmod(mode)
    with pytest.raises(
        ValueError,
        match=rf"compilation cache folder {cache} can be written by other users.*"
        rf"chmod 700 {cache}.*CASADI_MANIP_CACHE",
    ):
        _load_in_process(cache, monkeypatch)


def test_cached_file_writable_by_others_is_refused(cache, monkeypatch):  # gh-12
    lib = _library(cache)
    lib.chmod(0o664)
    with pytest.raises(ValueError, match=rf"cached file {lib} can be written by other users.*delete it"):
        _load_in_process(cache, monkeypatch)


def test_cache_folder_of_another_user_is_refused(cache, monkeypatch):  # gh-12
    monkeypatch.setattr(os, "geteuid", lambda: os.stat(cache).st_uid + 1)
    with pytest.raises(ValueError, match=rf"compilation cache folder {cache} belongs to another user"):
        _load_in_process(cache, monkeypatch)


def test_concurrent_builds_end_with_library_and_matching_digest(tmp_path):  # gh-12
    cache = tmp_path / "cache"
    env = dict(os.environ, CASADI_MANIP_CACHE=str(cache))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _SCRIPT],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs, strict=False):
        assert p.returncode == 0, err
        assert eval(out.strip()) == pytest.approx(EXPECTED, rel=1e-15)
    assert _digest_matches(_library(cache))
    assert not [p for p in cache.iterdir() if p.is_dir()]
