"""Names from a URDF are data in the generated bundle; its functions report results that are
not numbers; a full disk is a clear error (issue 17).

gh-17: a joint named ``x"); fclose(fopen("PWNED", "w")); printf("`` gave a bundle that built
with ``-Werror`` and created a file when ``./example`` ran; a name holding ``*/`` put code into
the header; names with a quote or a newline gave a bundle that did not build while codegen
exited 0.  The bundle's functions returned 0 with NaN or inf outputs, and its forward dynamics
did not check the mass matrix.  On a full disk, codegen ended in "the generated header does not
declare forward_dynamics".

One hostile bundle (the UR5 of tests/data with its joints, links and robot renamed) is written
by the command line and built by the command line it prints, once; one small bundle (the double
pendulum) is compiled with the address and undefined-behaviour sanitizers, once.
"""

import csv
import errno
import html
import io
import json
import os
import random
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from xml.sax.saxutils import quoteattr

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from casadi_manip.codegen.bundle import JOINT_MACRO_PREFIX, bundle_closed_loop, joint_macros, write_bundle
from casadi_manip.codegen.compiler import STRICT_FLAGS
from casadi_manip.codegen.encode import (
    c_identifier,
    c_identifier_problem,
    c_string_literal,
    c_string_value,
    markdown_text,
    markdown_value,
    unique_c_identifiers,
)
from casadi_manip.codegen.generate import lean
from casadi_manip.model import Robot
from casadi_manip.model.dynamics import RCOND_MIN

CC = os.environ.get("CC", "cc")
pytestmark = pytest.mark.skipif(shutil.which(CC) is None, reason="no C compiler")

ROBOTS = Path(__file__).parents[1] / "data" / "robots"
UR5, PENDULUM = ROBOTS / "ur5_robot.urdf", ROBOTS / "double_pendulum.urdf"
_MARKDOWN = "a|b `code` <b>bold</b> *x* [l](u) &amp;"
#: The UR5's joints renamed: the injection of the issue, a name that closes a comment and
#: holds a newline, two names with the same C identifier (printf formats, trigraphs, non-ASCII
#: letters, Markdown and HTML, a trailing backslash), and two C keywords.
JOINTS = {
    "shoulder_pan_joint": 'x"); fclose(fopen("PWNED", "w")); printf("',
    "shoulder_lift_joint": (
        '*/ __attribute__((constructor)) static void pwn(void) { fclose(fopen("PWNED", "w")); '
        "} /*\n#error newline"
    ),
    "elbow_joint": f"wrist 1 %n%s ??= ??/ é1ab ☃ {_MARKDOWN} \\",
    "wrist_1_joint": f"wrist-1-%n%s ??= ??/ é1ab ☃ {_MARKDOWN} \\",
    "wrist_2_joint": "int",
    "wrist_3_joint": "return",
}
LINKS = {
    "upper_arm_link": 'int */ "%n" ??/ \\',
    "forearm_link": "return\t\\x41 ??' */ /*",
    "tool0": 'tool */ "0" ??/ \\',
}
ROBOT_NAME = 'ur5 */ "x"\n#error robot \\'
TOOL = LINKS["tool0"]


def hostile_urdf(path: Path) -> Path:
    """The UR5 of tests/data with :data:`JOINTS`, :data:`LINKS` and :data:`ROBOT_NAME`
    (attribute values escaped for XML: a newline as ``&#10;``)."""
    text = UR5.read_text()
    for old, new in {**JOINTS, **LINKS}.items():
        assert f'"{old}"' in text, old
        text = text.replace(f'"{old}"', quoteattr(new))
    text = text.replace('<robot name="ur5"', f"<robot name={quoteattr(ROBOT_NAME)}", 1)
    path.write_text(text, encoding="utf-8")
    return path


def _no_pwned(root: Path) -> None:
    assert not list(root.rglob("PWNED")), "a name ran as code"


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """The hostile bundle: written by ``casadi-manip codegen --robot --tool`` into a folder whose
    name is itself hostile for a shell, built and run with the build line the command prints."""
    root = tmp_path_factory.mktemp("names")
    urdf = hostile_urdf(root / "hostile.urdf")
    out = root / "bundle $(touch PWNED) 'q' `touch PWNED`"
    env = {**os.environ, "MAKEFLAGS": "-s --no-print-directory"}
    cli = subprocess.run(
        [
            sys.executable,
            "-m",
            "casadi_manip",
            "codegen",
            "--robot",
            str(urdf),
            "--tool",
            TOOL,
            "--out",
            str(out),
        ],
        cwd=root,
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert cli.returncode == 0, cli.stderr
    line = re.search(r"build with: (.*)$", cli.stdout, flags=re.MULTILINE).group(1)
    build = subprocess.run(["sh", "-c", line], cwd=root, capture_output=True, text=True, env=env, check=False)
    return SimpleNamespace(
        root=root,
        out=out,
        urdf=urdf,
        cli=cli,
        line=line,
        build=build,
        robot=Robot.from_urdf(urdf, tool=TOOL),
        header=(out / "casadi_manip_bundle.h").read_text(encoding="utf-8"),
    )


def test_the_hostile_robot_reads_back_its_names(hostile):
    assert hostile.robot.joint_names == tuple(JOINTS.values()) and hostile.robot.model == ROBOT_NAME
    assert any(LINKS["upper_arm_link"] in n for n in hostile.robot.parameter_names)


def test_no_name_runs_and_the_bundle_builds_without_warnings(hostile):
    """gh-17: the printed build line builds the bundle warning-free with the strict flags and
    runs ./example to its end; no file is created by a name, by the shell or by the program."""
    assert hostile.build.returncode == 0, hostile.build.stderr
    assert "warning" not in hostile.build.stderr.lower(), hostile.build.stderr
    assert (hostile.out / "example").exists()
    _no_pwned(hostile.root)
    assert shlex.split(hostile.line) == ["make", "-C", str(hostile.out), "&&", str(hostile.out / "example")]


def test_example_csv_header_names_every_joint(hostile):
    rows = list(csv.reader(io.StringIO(hostile.build.stdout, newline="")))
    joints = hostile.robot.joint_names
    assert rows[0] == [
        "t",
        *(f"q_{j}" for j in joints),
        *(f"qd_{j}" for j in joints),
        *(f"tau_{j}" for j in joints),
        "Fx_hat",
        "Fy_hat",
        "Fz_hat",
        "Mx_hat",
        "My_hat",
        "Mz_hat",
    ]
    assert len(rows) == 1002 and all(len(r) == len(rows[0]) for r in rows)
    assert np.all(np.isfinite(np.array(rows[1:], dtype=float)))


def _literals(text: str) -> list[str]:
    """Every C string literal of ``text`` (which has no character constants)."""
    return re.findall(r'"(?:[^"\\\n]|\\.)*"', text)


def test_header_holds_the_names_only_inside_comments(hostile):
    """The preprocessor (which removes comments) finds no trace of any name in the header: no
    code, no string, no #error; the names are in the comments as C string literals."""
    pre = subprocess.run(
        [CC, "-std=c99", "-E", "-P", "-x", "c", str(hostile.out / "casadi_manip_bundle.h")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert pre.returncode == 0 and pre.stderr == "", pre.stderr
    for word in ("PWNED", "fclose", "constructor", "ur5", "error", "%n"):
        assert word not in pre.stdout, word
    assert '"' not in pre.stdout
    comments = "".join(re.findall(r"/\*.*?\*/", hostile.header, flags=re.DOTALL))
    shown = {c_string_value(lit) for lit in _literals(comments)}
    robot = hostile.robot
    assert {*robot.joint_names, robot.model, *robot.parameter_names} <= shown


def test_header_joint_macros_are_unique_identifiers_naming_each_joint(hostile):
    found = re.findall(r"^#define (\w+) (\d+) /\* (\".*\") \*/$", hostile.header, flags=re.MULTILINE)
    robot = hostile.robot
    assert [int(i) for _, i, _ in found] == list(range(robot.n_dof))
    assert [c_string_value(lit) for _, _, lit in found] == list(robot.joint_names)
    macros = [m for m, _, _ in found]
    assert macros == joint_macros(robot.joint_names) and len(set(macros)) == robot.n_dof
    assert all(m.startswith(JOINT_MACRO_PREFIX) and c_identifier_problem(m) is None for m in macros)
    # elbow and wrist 1 give the same identifier: the second gets a suffix
    assert c_identifier(robot.joint_names[2]) == c_identifier(robot.joint_names[3])
    assert macros[3] != macros[2] and macros[3].endswith("_2") and len(macros[2]) == 63
    assert f"#define CASADI_MANIP_N_JOINTS {robot.n_dof}" in hostile.header


def test_the_c_compiler_reads_every_literal_of_the_header_back_to_the_name(hostile, tmp_path):
    """Decoded by the C compiler itself (C99, trigraphs on): each literal the header shows is
    the name, byte for byte."""
    literals = _literals("".join(re.findall(r"/\*.*?\*/", hostile.header, flags=re.DOTALL)))
    values = _compile_and_print(literals, tmp_path)
    assert values == [c_string_value(lit) for lit in literals]
    assert set(hostile.robot.joint_names) <= set(values)


def test_readme_names_every_joint_and_renders_as_text(hostile):
    """The README's joint table: each name encoded for Markdown decodes to the name, and a
    Markdown renderer shows it as text (no tag, no extra cell, no code span)."""
    import markdown

    readme = (hostile.out / "README.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| (\d+) \| (.*) \| `(\w+)` \|$", readme, flags=re.MULTILINE)
    robot = hostile.robot
    assert [markdown_value(name) for _, name, _ in rows] == list(robot.joint_names)
    assert [m for _, _, m in rows] == joint_macros(robot.joint_names)
    assert (
        markdown_value(re.search(r"Generated C for the model (.*) \(6 joints", readme).group(1)) == ROBOT_NAME
    )
    page = markdown.markdown(readme, extensions=["tables"])
    body = page[page.index("<th>joint</th>") :]
    body = body[: body.index("</table>")]
    cells = re.findall(
        r"<tr>\n<td[^>]*>(\d+)</td>\n<td>(.*?)</td>\n<td><code>(\w+)</code></td>\n</tr>",
        body,
        flags=re.DOTALL,
    )
    assert [html.unescape(text) for _, text, _ in cells] == list(robot.joint_names)
    assert "<b>" not in page and "<code>code</code>" not in page and "<em>x</em>" not in page


def test_cli_output_shows_the_names_printable(hostile):
    model_line = next(line for line in hostile.cli.stdout.splitlines() if line.startswith("model "))
    assert model_line.startswith("model " + ROBOT_NAME.replace("\n", "\\n") + ", controller adaptive")
    assert not [line for line in hostile.cli.stdout.splitlines() if line.startswith("#error")]
    assert json.loads((hostile.out / "work_sizes.json").read_text())["adaptive"]["sz_arg"] == 9


# ---------------------------------------------------------------- the encoders
_HOSTILE_CHARS = list("*/\\?\"'\n\r\t\x00\x01\x7f %nxX0123456789abcdefABCDEF=(|`<>&é☃名\u200b\U0001f600")


def _compile_and_print(literals: list[str], folder: Path) -> list[str]:
    """The values of C string literals as a C99 program compiled with the strict flags prints
    them, each also written inside a comment (which must not end early)."""
    body = "\n".join(f"  /* {lit} */ {lit}," for lit in literals)
    program = folder / "literals.c"
    program.write_text(
        "#include <stdio.h>\n"
        f"static const char* const TEXT[] = {{\n{body}\n}};\n"
        f"static const size_t SIZE[] = {{{', '.join(f'sizeof {lit} - 1' for lit in literals)}}};\n"
        "int main(void) {\n  size_t i;\n"
        "  for (i = 0; i < sizeof SIZE / sizeof SIZE[0]; ++i) {\n"
        '    printf("%zu:", SIZE[i]);\n    fwrite(TEXT[i], 1, SIZE[i], stdout);\n'
        "  }\n  return 0;\n}\n",
        encoding="ascii",
    )
    exe = folder / "literals"
    proc = subprocess.run(
        [CC, "-std=c99", *STRICT_FLAGS, "-o", str(exe), str(program)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    out, values = subprocess.run([str(exe)], capture_output=True, check=True).stdout, []
    while out:  # each value: its length in bytes, ":", its bytes
        size, out = out.split(b":", 1)
        values.append(out[: int(size)].decode("utf-8", "surrogatepass"))
        out = out[int(size) :]
    return values


def test_c_string_literals_are_read_back_by_the_c_compiler(tmp_path):
    """Random text over the characters that break C (comment ends, trigraphs, escapes that could
    run into a following digit, control and non-ASCII characters) and the hostile names: the
    compiled program prints each one exactly, and putting the literal in a comment changes
    nothing."""
    rng = random.Random(17)
    texts = ["".join(rng.choice(_HOSTILE_CHARS) for _ in range(rng.randint(0, 24))) for _ in range(400)]
    texts += [*JOINTS.values(), *LINKS.values(), ROBOT_NAME, "??/", "?" * 7, "*" * 5 + "/" * 5, "é1", "\\"]
    assert _compile_and_print([c_string_literal(t) for t in texts], tmp_path) == texts


@given(st.text())
def test_encoders_round_trip_and_stay_in_their_context(text):
    literal = c_string_literal(text)
    assert c_string_value(literal) == text
    assert all(" " <= c <= "~" for c in literal) and literal[0] == literal[-1] == '"'
    assert not any(s in literal for s in ("*/", "/*", "??"))
    md = markdown_text(text)
    assert markdown_value(md) == text
    assert not any(c in md.replace("\\|", "").replace("\\`", "").replace("\\<", "") for c in "|`<>\n\r")
    ident = c_identifier(text)
    assert c_identifier_problem(ident) is None and len(ident) <= 63


@given(st.lists(st.text(max_size=8), max_size=8))
def test_unique_c_identifiers_are_unique_and_valid(names):
    idents = unique_c_identifiers(names, "P_")
    assert len(set(idents)) == len(names)
    assert all(i.startswith("P_") and c_identifier_problem(i) is None for i in idents)


# ------------------------------------------------------------- return codes
_SANITIZE = (
    "-fsanitize=address,undefined,float-cast-overflow",
    "-fno-sanitize-recover=all",
    "-fno-omit-frame-pointer",
)
_CODES = {"CASADI_MANIP_OK": 0, "CASADI_MANIP_NONFINITE": 2, "CASADI_MANIP_ILL_CONDITIONED": 3}

#: A driver for every function of a bundle: each line of stdin is a function's index, a mask of
#: the outputs to pass as null, then every input entry; each line of stdout is the return code,
#: then every entry of the outputs passed.  Every array is allocated at its exact size, so that
#: the address sanitizer sees any access beyond it.
_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "casadi_manip_bundle.h"

typedef int (*call_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
typedef casadi_int (*count_t)(void);
typedef const casadi_int* (*sparsity_t)(casadi_int);
struct entry { call_t call; work_t work; count_t n_in, n_out; sparsity_t in, out; };
#define ENTRY(f) {f, f##_work, f##_n_in, f##_n_out, f##_sparsity_in, f##_sparsity_out}
static const struct entry FUNCTIONS[] = {@entries@};

static casadi_int numel(const casadi_int* sparsity) { return sparsity[0] * sparsity[1]; }

int main(void) {
  int f, mask;
  while (scanf("%d %d", &f, &mask) == 2) {
    const struct entry* e = &FUNCTIONS[f];
    casadi_int sz_arg, sz_res, sz_iw, sz_w, i, k, n_in = e->n_in(), n_out = e->n_out();
    const casadi_real** arg;
    casadi_real **res, *w;
    casadi_int* iw;
    int code;
    e->work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    arg = malloc(sizeof *arg * sz_arg);
    res = malloc(sizeof *res * sz_res);
    iw = malloc(sizeof *iw * (sz_iw + 1));
    w = malloc(sizeof *w * (sz_w + 1));
    for (i = 0; i < n_in; ++i) {
      casadi_real* x = malloc(sizeof *x * numel(e->in(i)));
      for (k = 0; k < numel(e->in(i)); ++k) {
        if (scanf("%lf", &x[k]) != 1) return 3;
      }
      arg[i] = x;
    }
    for (i = 0; i < n_out; ++i) res[i] = (mask >> i) & 1 ? 0 : malloc(sizeof **res * numel(e->out(i)));
    code = e->call(arg, res, iw, w, 0);
    printf("%d", code);
    for (i = 0; i < n_out; ++i) {
      if (!res[i]) continue;
      for (k = 0; k < numel(e->out(i)); ++k) printf(" %.17g", res[i][k]);
      free(res[i]);
    }
    printf("\n");
    for (i = 0; i < n_in; ++i) free((void*)arg[i]);
    free(arg);
    free(res);
    free(iw);
    free(w);
  }
  return 0;
}
"""


def _sanitizers_work(folder: Path) -> bool:
    probe = folder / "probe.c"
    probe.write_text("#include <stdlib.h>\nint main(void) { free(malloc(8)); return 0; }\n")
    built = subprocess.run(
        [CC, *_SANITIZE, "-o", str(folder / "probe"), str(probe)], capture_output=True, check=False
    )
    return (
        built.returncode == 0
        and subprocess.run([str(folder / "probe")], capture_output=True, check=False).returncode == 0
    )


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    """The double pendulum's bundle (10 steps of rollout), compiled with the sanitizers: the
    bundle's object, the driver and the example (its step made huge, so that it fails)."""
    folder = tmp_path_factory.mktemp("sanitized")
    if not _sanitizers_work(folder):
        pytest.skip(f"{CC} cannot build and run a program with {' '.join(_SANITIZE)}")
    robot = Robot.from_urdf(PENDULUM)
    b = write_bundle(folder / "bundle", robot, t_final=0.01)
    names = list(b.work)
    flags = [CC, "-std=c99", "-O1", "-g", *STRICT_FLAGS, *_SANITIZE]
    obj = b.folder / "casadi_manip_bundle.o"
    subprocess.run(
        [*flags, "-c", "-o", str(obj), str(b.folder / "casadi_manip_bundle.c")],
        check=True,
        capture_output=True,
    )
    (b.folder / "driver.c").write_text(_DRIVER.replace("@entries@", ", ".join(f"ENTRY({n})" for n in names)))
    example = (b.folder / "example.c").read_text()
    example, n = re.subn(r"const casadi_real h = [^;]+;", "const casadi_real h = 1e300;", example)
    assert n == 1
    (b.folder / "huge_step.c").write_text(example)
    for program in ("driver", "huge_step"):
        proc = subprocess.run(
            [*flags, "-o", str(b.folder / program), str(b.folder / f"{program}.c"), str(obj), "-lm"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    _, loop = bundle_closed_loop(robot, b.controller)
    functions = {n: robot.functions[n] for n in names if n in robot.functions.available()}
    functions["forward_dynamics"] = robot.check_functions["forward_dynamics"]
    functions.update(
        {
            loop.controller.name: loop.controller.function,
            "closed_loop_step": loop.rk4_step,
            "closed_loop_outputs": loop.outputs,
            "closed_loop_rollout": loop.rollout(b.n_steps),
        }
    )
    return SimpleNamespace(
        bundle=b, robot=robot, loop=loop, names=names, functions={n: lean(functions[n]) for n in names}
    )


def _run_driver(s, calls: list[tuple[str, int, list[np.ndarray]]]) -> list[tuple[int, np.ndarray]]:
    lines = [
        f"{s.names.index(name)} {mask} " + " ".join(repr(float(v)) for a in args for v in np.ravel(a, "F"))
        for name, mask, args in calls
    ]
    proc = subprocess.run(
        [str(s.bundle.folder / "driver")],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr[-3000:]
    results = [line.split() for line in proc.stdout.splitlines()]
    assert len(results) == len(calls)
    return [(int(r[0]), np.array([float(v) for v in r[1:]])) for r in results]


def _nominal(s, fn: ca.Function, rng) -> list[np.ndarray]:
    p0 = s.robot.inertial_parameters()
    args = []
    for i in range(fn.n_in()):
        name, shape = fn.name_in(i), (fn.size1_in(i), fn.size2_in(i))
        if name in ("p", "p_plant", "p_controller"):
            args.append(p0)
        elif name == "h":
            args.append(np.array([1e-3]))
        else:
            args.append(rng.uniform(-1.0, 1.0, shape))
    return args


def _expected(fn: ca.Function, args) -> tuple[int, np.ndarray, float | None]:
    """The code the bundle must return (the Function evaluated by CasADi), its outputs
    flattened, and the reciprocal condition (forward_dynamics) or None."""
    outs = [
        np.array(o, dtype=float).ravel("F")
        for o in fn.call(
            [
                ca.DM(np.atleast_2d(a).reshape(fn.size1_in(i), fn.size2_in(i), order="F"))
                for i, a in enumerate(args)
            ]
        )
    ]
    rcond = float(outs[fn.name_out().index("rcond")][0]) if "rcond" in fn.name_out() else None
    if rcond is not None and not rcond >= RCOND_MIN:
        code = _CODES["CASADI_MANIP_ILL_CONDITIONED"]
    elif not all(np.all(np.isfinite(o)) for o in outs):
        code = _CODES["CASADI_MANIP_NONFINITE"]
    else:
        code = _CODES["CASADI_MANIP_OK"]
    return code, np.concatenate(outs), rcond


def test_header_defines_the_documented_return_codes(sanitized):
    header = (sanitized.bundle.folder / "casadi_manip_bundle.h").read_text()
    for macro, value in _CODES.items():
        assert f"#define {macro} {value}\n" in header
    assert f"#define CASADI_MANIP_RCOND_MIN {RCOND_MIN!r}\n" in header
    assert "On any nonzero code every entry of every output whose res[i] is not null is NaN" in header
    readme = (sanitized.bundle.folder / "README.md").read_text()
    assert "## Return codes" in readme and all(
        f"`{macro}` ({value})" in readme for macro, value in _CODES.items()
    )


def test_every_function_returns_the_documented_code_on_extreme_inputs(sanitized):
    """gh-17: NaN, inf and huge values in each input of each function of the bundle, run under
    the address and undefined-behaviour sanitizers: the code is the one the header documents for
    what CasADi computes from the same inputs, the outputs are the results on CASADI_MANIP_OK and
    NaN (but rcond) otherwise."""
    rng = np.random.default_rng(17)
    calls, expected = [], []
    for name in sanitized.names:
        fn = sanitized.functions[name]
        nominal = _nominal(sanitized, fn, rng)
        cases = [nominal]
        for i in range(fn.n_in()):
            for value in (np.nan, np.inf, -np.inf, 1e300, -1e308, 5e-324):
                for entries in (slice(0, 1), slice(None)):  # the first entry, every entry
                    args = [a.copy() for a in nominal]
                    args[i].reshape(-1)[entries] = value
                    cases.append(args)
        for args in cases:
            calls.append((name, 0, args))
            expected.append((name, *_expected(fn, args)))
    results = _run_driver(sanitized, calls)
    seen = set()
    for (name, code, outs, rcond), (got_code, got) in zip(expected, results, strict=False):
        assert got_code == code, (name, got_code, code)
        seen.add(code)
        if code == 0:
            assert np.abs(got - outs).max() <= 1e-9 * max(1.0, np.abs(outs).max()), name
            continue
        if rcond is None:
            assert np.all(np.isnan(got)), name
        else:  # forward_dynamics: qdd NaN, rcond kept
            assert np.all(np.isnan(got[:-1])) and (got[-1] == rcond or np.isnan(rcond)), name
    assert seen == {0, 2, 3}


def test_forward_dynamics_refuses_a_singular_mass_matrix(sanitized):
    """The check of the compiled Python path: a massless second link, or no inertia at all,
    makes D singular (rcond 0): CASADI_MANIP_ILL_CONDITIONED, with res[1] given or null;
    a well-conditioned D at the same q gives the accelerations."""
    fn = sanitized.functions["forward_dynamics"]
    q, qd, tau, F = np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([1.0, -2.0]), np.zeros(6)
    p0 = sanitized.robot.inertial_parameters()
    massless = p0.copy()
    massless[10:] = 0.0
    calls = [
        ("forward_dynamics", mask, [q, qd, tau, F, p])
        for p in (p0, massless, np.zeros_like(p0))
        for mask in (0, 2)
    ]
    (ok, ok_null, *singular) = _run_driver(sanitized, calls)
    qdd_ref = sanitized.robot.forward_dynamics(q, qd, tau)
    assert ok[0] == ok_null[0] == 0
    assert np.abs(ok[1][:2] - qdd_ref).max() <= 1e-9 * np.abs(qdd_ref).max() and np.array_equal(
        ok_null[1], ok[1][:2]
    )
    assert ok[1][2] == pytest.approx(float(fn(q, qd, tau, F, p0)[1]), rel=1e-12) and ok[1][2] >= RCOND_MIN
    for k, (code, got) in enumerate(singular):
        assert code == _CODES["CASADI_MANIP_ILL_CONDITIONED"], k
        assert np.all(np.isnan(got[:2])) and (k % 2 == 1 or got[2] == 0.0), (k, got)


def test_example_stops_with_a_message_when_a_step_is_not_finite(sanitized):
    proc = subprocess.run(
        [str(sanitized.bundle.folder / "huge_step")], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 1
    assert re.fullmatch(
        r"example: closed_loop_step returned 2 at t = 0 \(an output is NaN or inf\): stopped\n", proc.stderr
    ), proc.stderr
    header, first, *rest = proc.stdout.splitlines()
    assert header.startswith("t,q_") and first.startswith("0,") and not rest  # stopped after the first row


# ---------------------------------------------------------------- full disk
def _run_cli(argv, capsys):
    from casadi_manip.cli import main

    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_full_disk_while_casadi_writes_is_a_clear_error(tmp_path, monkeypatch, capsys):
    """gh-17: on a full disk CasADi writes a cut-short header without an error, and codegen ended
    in "the generated header does not declare forward_dynamics". Now: the file that could not be
    written, status 2, nothing left (CasADi's write is simulated by cutting its header short)."""
    generate = ca.CodeGenerator.generate

    def cut_short(self, prefix=""):
        written = generate(self, prefix)
        for header in Path(prefix).glob("*.h"):
            header.write_bytes(header.read_bytes()[:4096])
        return written

    monkeypatch.setattr(ca.CodeGenerator, "generate", cut_short)
    out = tmp_path / "bundle"
    code, stdout, err = _run_cli(["codegen", "--out", str(out)], capsys)
    assert code == 2 and stdout == ""
    assert err == (
        f"casadi-manip: error: {out / 'casadi_manip_bundle.h'}: could not be written completely "
        "(CasADi stopped short: is the disk full?)\n"
    )
    assert os.listdir(tmp_path) == []


def test_full_disk_while_the_bundle_is_written_is_a_clear_error(tmp_path, monkeypatch, capsys):
    write_text = Path.write_text

    def full(self, *args, **kwargs):
        if self.name == "README.md":
            raise OSError(
                errno.ENOSPC, os.strerror(errno.ENOSPC)
            )  # as a write() on a full disk: no file name
        return write_text(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "bundle"
    code, stdout, err = _run_cli(["codegen", "--out", str(out)], capsys)
    assert code == 2 and stdout == ""
    assert err == f"casadi-manip: error: {out / 'README.md'}: {os.strerror(errno.ENOSPC)}\n"
    assert os.listdir(tmp_path) == []
