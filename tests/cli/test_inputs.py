"""The command line and its output folders under hostile input (issue 12).

One error path (``casadi-manip: error: ...``, status 2; Ctrl-C: one line, status 130),
option values refused by their type with the option named, every argument and the output
folder checked before any work, memory estimated up front, C names checked, and output
folders swapped in whole so that a kill never leaves a mix of old and new.
"""

import argparse
import errno
import os
import signal
import subprocess
import sys
import textwrap
import time

import casadi as ca
import pytest

from casadi_manip import _budget, _output
from casadi_manip.cli import main
from casadi_manip.cli.main import build_parser

#: Commands that write an output folder, with the arguments they need besides --out.
WRITERS = {
    "reproduce": [],
    "montecarlo": [],
    "payload": [],
    "codegen": [],
    "identify": ["--robot", "r.urdf", "--data", "d.csv"],
}


def _run(argv, capsys) -> tuple[int, str]:
    """``main(argv)`` in-process: ``(status, stderr)``; a usage error's SystemExit is a status too."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def _no_work(monkeypatch):
    """Make every command fail loudly if it starts working (loads a robot, runs a study)."""
    from casadi_manip.cli import codegen, identify, montecarlo, payload
    from casadi_manip.studies import reproduce

    def boom(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    for module in (codegen, identify, montecarlo, payload):
        for loader in ("load_robot", "load_model"):
            if hasattr(module, loader):
                monkeypatch.setattr(module, loader, boom)
    monkeypatch.setattr(reproduce, "_reproduce_into", boom)


# ------------------------------------------------------------ option types
@pytest.mark.parametrize(
    "argv,message",
    [
        (["reproduce", "--dt", "nan"], "argument --dt: --dt must be positive and finite, got 'nan'"),  # gh-12
        (["reproduce", "--dt", "0"], "--dt must be positive and finite, got '0'"),  # gh-12
        (["montecarlo", "--seed", "-1"], "--seed must be a non-negative integer, got '-1'"),  # gh-12
        (["montecarlo", "--runs", "1e400"], "--runs must be at most"),  # gh-12: no OverflowError
        (["montecarlo", "--runs", "9" * 400], "--runs must be at most"),  # gh-12: a 400-digit number
        (["montecarlo", "--runs", "2.5"], "--runs must be a positive integer, got '2.5'"),  # gh-12
        (["montecarlo", "--runs", "0x10"], "--runs must be a positive integer"),  # gh-12
        (
            ["montecarlo", "--uncertainty", "inf"],
            "--uncertainty must be a fraction in [0, 1), got 'inf'",
        ),  # gh-12
        (["montecarlo", "--initial-guess", "nan"], "--initial-guess must be a finite number"),  # gh-12
        (["montecarlo", "--workers", "0"], "--workers must be a positive integer"),  # gh-12
        (["payload", "--dt", "inf"], "--dt must be positive and finite, got 'inf'"),  # gh-12
        (
            ["payload", "--t-final", "1e400"],
            "--t-final must be positive and finite",
        ),  # gh-12: overflows to inf
        (["payload", "--payload-mass=-1"], "--payload-mass must be positive and finite"),  # gh-12
        (["payload", "--seed", "abc"], "--seed must be a non-negative integer, got 'abc'"),  # gh-12
        (["codegen", "--out", "b", "--dt", "nan"], "--dt must be positive and finite"),  # gh-12
        (["controllability", "--horizon", "0"], "--horizon must be positive and finite"),  # gh-12
        (["controllability", "--speed-scale", "nan"], "--speed-scale must be positive and finite"),  # gh-12
        (["controllability", "--tol", "0"], "--tol must be positive and finite"),  # gh-12, gh-19
        (["fit-operating-point", "--starts", "1e400"], "--starts must be at most"),  # gh-12
        (["identify", "--order", "1"], "--order must be an integer >= 2, got '1'"),  # gh-12
        (["identify", "--window", "0"], "--window must be a positive integer"),  # gh-12
        (["identify", "--holdout", "nan"], "--holdout must be a finite number"),  # gh-12
        (["identify", "--regularization", "0"], "--regularization must be positive and finite"),  # gh-12
        (
            ["payload", "--robot", ""],
            "--robot must name a file, got ''",
        ),  # gh-12: '' read as "not given" before
        (["montecarlo", "--params", ""], "--params must name a file, got ''"),  # gh-12
        (["controllability", "--tool", " "], "--tool must be a name"),  # gh-12
        (["identify", "--data", ""], "--data must name a file"),  # gh-12
        (
            ["controllability", "--robot", "9" * 400],
            "--robot: cannot read 999",
        ),  # gh-12: a name too long (OSError)
    ],
)
def test_option_types_name_the_option(argv, message, capsys):
    code, err = _run(argv, capsys)
    assert code == 2
    assert message in err and "Traceback" not in err


def test_exact_integers_are_read_exactly(capsys):
    # gh-12: 1e3 is the integer 1000; the parsed value is an int, not a float.
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    args = sub.choices["montecarlo"].parse_args(["--runs", "1e3", "--seed", "7"])
    assert args.runs == 1000 and isinstance(args.runs, int) and args.seed == 7


def test_help_states_every_default():
    # gh-12: every option with a default shows it once, as the formatter appends it; one
    # whose default is None says in words what it does then.  (optimize: its own helper.)
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command, parser in sub.choices.items():
        if command == "optimize":
            continue
        formatter = parser._get_formatter()
        for action in parser._actions:
            if not action.option_strings or action.required or action.default in (False, argparse.SUPPRESS):
                continue
            text = formatter._expand_help(action) if action.help else ""
            where = f"{command} {action.option_strings[-1]}: {text!r}"
            if action.default is None:
                assert "default" in text, where
            else:
                assert text.count("default") == 1 and f"(default: {action.default})" in text, where


# ------------------------------------------------------ one error path
def test_value_error_os_error_interrupt_and_bugs(tmp_path, monkeypatch, capsys):
    from casadi_manip.studies import reproduce

    out = tmp_path / "results"
    argv = ["reproduce", "--out", str(out), "--no-sweep"]

    def disk_full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(reproduce, "_reproduce_into", disk_full)
    code, err = _run(argv, capsys)  # gh-12: one line naming the folder, status 2
    assert code == 2 and err == f"casadi-manip: error: {out}: No space left on device\n"
    assert not out.exists()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "_reproduce_into", interrupted)
    code, err = _run(argv, capsys)  # gh-12: Ctrl-C is one line, status 130, nothing written
    assert code == 130 and err == "casadi-manip: interrupted\n"
    assert sorted(os.listdir(tmp_path)) == []

    def interrupted_in_c(*args, **kwargs):
        # Ctrl-C inside a C extension's callback surfaces as a SystemError caused by it.
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<function DM.__array__> returned a result with an exception set") from exc

    monkeypatch.setattr(reproduce, "_reproduce_into", interrupted_in_c)
    code, err = _run(argv, capsys)  # gh-12: found by the real-SIGINT test below
    assert code == 130 and err == "casadi-manip: interrupted\n"

    def bug(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(reproduce, "_reproduce_into", bug)
    with pytest.raises(ZeroDivisionError):  # gh-12: a bug is not hidden behind a message
        main(argv)


#: ``python -m casadi_manip.cli`` with Python's own SIGINT handler installed first: a background job of
#: a shell inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler, so a test
#: launched that way would send its Ctrl-C to a child that ignores it.
CLI_WITH_SIGINT = (
    "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "runpy.run_module('casadi_manip.cli', run_name='__main__', alter_sys=True)"
)


def test_sigint_during_a_run_is_one_line_and_status_130(tmp_path):
    # gh-12: a real SIGINT to a running montecarlo: status 130, one line, no traceback, no output.
    out = tmp_path / "mc"
    proc = subprocess.Popen(
        [sys.executable, "-c", CLI_WITH_SIGINT, "montecarlo", "--runs", "1000000", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = iter(proc.stderr.readline, "")
        first = next((line for line in lines if line.startswith("compiling")), "")  # the command is running
        assert first, "montecarlo ended before compiling"
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=120)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, rest
    assert "Traceback" not in rest and rest.count("casadi-manip: interrupted") == 1
    assert (
        rest.endswith("\ncasadi-manip: interrupted\n") or rest == "casadi-manip: interrupted\n"
    )  # a line of its own
    assert os.listdir(tmp_path) == []  # no output folder, no temporary


# ------------------------------------------------ output folders, up front
@pytest.mark.parametrize("command", sorted(WRITERS))
def test_output_folder_checked_before_any_work(command, tmp_path, monkeypatch, capsys):
    _no_work(monkeypatch)
    monkeypatch.chdir(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("mine")
    params = tmp_path / "inputs" / "p.toml"
    params.parent.mkdir()
    params.write_text("")
    project = tmp_path / "project"
    (project / "src").mkdir(parents=True)
    reads = [] if command == "reproduce" else ["--params", str(params)]  # reproduce reads no file
    cases = [
        ("", "--out must name a folder, got ''"),  # gh-12: '' would write into the current folder
        (str(blocker), f"--out {blocker} exists and is not a folder"),  # gh-12
        (str(blocker / "sub"), "cannot write to output folder"),  # gh-12
        (".", "is the current folder"),  # gh-12: the folder is replaced as a whole
        (str(project), "holds folders, so it is not an earlier result"),  # gh-12: e.g. /tmp or a project
        *(
            [(str(tmp_path / "inputs"), "holds the input")] if reads else []
        ),  # gh-12: it would delete --params
    ]
    for out, message in cases:
        code, err = _run([command, *WRITERS[command], *reads, "--out", out], capsys)
        assert code == 2, (out, err)
        assert message in err and "Traceback" not in err, (out, err)
    assert sorted(os.listdir(tmp_path)) == ["file", "inputs", "project"] and blocker.read_text() == "mine"


def test_library_functions_check_their_folder_first(tmp_path):
    # gh-12: the library entry points refuse a bad folder before any work, naming "out".
    from casadi_manip.codegen.bundle import write_bundle
    from casadi_manip.studies.montecarlo import run_study
    from casadi_manip.studies.payload import run_study as payload_study
    from casadi_manip.studies.reproduce import reproduce

    blocker = tmp_path / "file"
    blocker.write_text("")
    for call in (
        lambda o: reproduce(o),
        lambda o: run_study(o, 5, 0),
        lambda o: payload_study(o, 5, 0),
        lambda o: write_bundle(o, None),
    ):
        for out, message in (
            ("", "out must name a folder"),
            (blocker, "exists and is not a folder"),
            (None, "out must be a folder path"),
        ):
            with pytest.raises(ValueError, match=message):
                call(out)


# --------------------------------------------------------- memory up front
def test_memory_estimates_refuse_before_work(tmp_path, monkeypatch, capsys):
    from casadi_manip.codegen import bundle
    from casadi_manip.studies.montecarlo import MonteCarlo

    monkeypatch.setattr(_budget, "available_memory", lambda: 8 * 10**9)  # the same answer on every machine

    def boom(*args, **kwargs):
        raise AssertionError("built before the memory was checked")

    monkeypatch.setattr(bundle, "bundle_closed_loop", boom)
    cases = [
        (["codegen", "--dt", "1e-7"], r"dt=1e-07 (--dt) with t_final=1 would need about 250 GB"),  # gh-12
        (["reproduce", "--dt", "1e-9", "--no-sweep"], "dt=1e-09 (--dt) would need about"),  # gh-12
        (["payload", "--runs", "10000000"], "runs=10000000 (--runs) of 4000 steps each would need about"),
    ]
    for argv, message in cases:
        code, err = _run([*argv, "--out", str(tmp_path / "out")], capsys)
        assert code == 2 and message in err and "more than half the 8 GB available" in err, err
    with pytest.raises(ValueError, match=r"dt=1e-09 with t_final=1 \(1e\+09 steps\) would need about"):
        MonteCarlo(dt=1e-9)  # gh-12: the rollouts grow as 1 / dt
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ C names
@pytest.mark.parametrize(
    "name,stem,message",
    [
        (
            "malloc",
            "lib",
            r"functions\[0\]\.name\(\) 'malloc' is a C keyword or a C standard-library name",
        ),  # gh-12
        ("main", "lib", r"'main' is a C keyword"),  # gh-12
        ("casadi_copy", "lib", "a name CasADi's generated C defines for itself"),  # gh-12
        ("f", "__f", "stem '__f' starts with a prefix C reserves"),  # gh-12
        ("f", "é", r"stem must be a C identifier .* 'é' holds characters other than ASCII"),  # gh-12
        ("f", "2d", r"stem must be a C identifier .* starts with a digit"),  # gh-12
        ("f", "int", r"stem 'int' is a C keyword"),  # gh-12
    ],
)
def test_c_names_are_checked(name, stem, message):
    from casadi_manip.codegen import compile_functions, generate_c

    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match=message):
        compile_functions([ca.Function(name, [x], [x])], stem)
    with pytest.raises(ValueError, match=r"name \(the C file name\)"):
        generate_c([ca.Function("f", [x], [x])], "é", "unused")  # gh-12


# ---------------------------------------------------------- parameter files
def test_hostile_parameter_files(tmp_path, capsys):
    big = tmp_path / "big.toml"
    big.write_text("[a]\n" + "b = [" * 10 + "1" + "]" * 10 + "\n" + "#" * 10_000_000)
    for path, message in (
        ("/dev/zero", "not a regular file"),  # gh-12: an endless device
        (str(big), "larger than"),
    ):  # gh-12: a 10 MB file
        code, err = _run(["controllability", "--params", path], capsys)
        assert code == 2 and message in err and path in err and "Traceback" not in err


def test_a_fifo_as_parameter_file_does_not_block(tmp_path):
    # gh-12: a FIFO is refused without being opened (opening it would wait for a writer).
    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    proc = subprocess.run(
        [sys.executable, "-m", "casadi_manip.cli", "controllability", "--params", str(fifo)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and "not a regular file" in proc.stderr and "Traceback" not in proc.stderr


def test_deeply_nested_parameter_file(tmp_path, capsys):  # gh-12
    nested = tmp_path / "nested.toml"
    nested.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")  # 10 kB: below the size limit
    code, err = _run(["controllability", "--params", str(nested)], capsys)
    assert code == 2 and str(nested) in err and "Traceback" not in err


# ------------------------------------------------------- atomic output folders
_WRITER = textwrap.dedent("""
    import sys, time
    from casadi_manip._output import output_folder
    with output_folder(sys.argv[1]) as tmp:
        (tmp / "a.txt").write_text("new")
        print("ready", flush=True)
        time.sleep(float(sys.argv[2]))
        (tmp / "b.txt").write_text("new")
""")


def _contents(folder) -> dict:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


def _siblings(folder) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name != folder.name)


def test_sigkill_leaves_the_old_result_and_the_next_run_cleans_up(tmp_path):
    out = tmp_path / "out"
    with _output.output_folder(out) as tmp:
        for name in "abc":
            (tmp / f"{name}.txt").write_text("old")
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(out), "60"], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGKILL)  # gh-12: killed while writing
    finally:
        proc.kill()
        proc.wait()
    assert _contents(out) == {"a.txt": "old", "b.txt": "old", "c.txt": "old"}  # the complete old result
    assert [s.startswith(f".out.tmp-{proc.pid}-") for s in _siblings(out)] == [
        True
    ]  # the dead run's temporary
    subprocess.run([sys.executable, "-c", _WRITER, str(out), "0"], check=True, capture_output=True)
    # gh-12: the new result replaces the folder as a whole (c.txt is gone) and the stale temporary too.
    assert _contents(out) == {"a.txt": "new", "b.txt": "new"} and _siblings(out) == []


def test_a_failed_run_creates_nothing(tmp_path):
    out = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError, match="failed"), _output.output_folder(out) as tmp:  # gh-12
        (tmp / "a.txt").write_text("partial")
        raise RuntimeError("failed")
    assert os.listdir(tmp_path) == []  # neither out nor its parent nor a temporary


def test_fallback_swap_and_its_recovery(tmp_path, monkeypatch):
    # gh-12: without renameat2 the swap is two renames; a run killed between them leaves the
    # old result aside as .out.old-<pid>-*, and the next run puts it back before it starts.
    monkeypatch.setattr(_output, "_renameat2", lambda: None)
    out = tmp_path / "out"
    for text in ("one", "two"):
        with _output.output_folder(out) as tmp:
            (tmp / "a.txt").write_text(text)
    assert _contents(out) == {"a.txt": "two"} and _siblings(out) == []
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True
    )
    pid = int(dead.stdout)
    out.rename(tmp_path / f".out.old-{pid}-0123abcd")  # the state right after the first rename
    (tmp_path / f".out.tmp-{pid}-4567ef89").mkdir()
    with pytest.raises(RuntimeError), _output.output_folder(out):
        raise RuntimeError("this run fails")
    assert _contents(out) == {"a.txt": "two"} and _siblings(out) == []


def test_exchange_swaps_two_folders_atomically(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("a")
    (b / "y").write_text("b")
    if not _output._exchange(a, b):
        pytest.skip("no renameat2(RENAME_EXCHANGE) here: the fallback is tested above")
    assert _contents(a) == {"y": "b"} and _contents(b) == {"x": "a"}  # gh-12
