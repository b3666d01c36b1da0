"""The documentation site builds with ``mkdocs build --strict``: any warning fails (issue 6);
it needs no file outside the repository, the API page covers the public API, and every
public function documents its parameters (issue 13)."""

import importlib
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def test_docs_build_strictly(tmp_path):
    """Strict (mkdocs.yml's validation makes a page left out of the nav, a dead link or anchor
    a warning), and without the theme's end-of-life banner: the test runs with the banner
    allowed, so a theme version that prints it fails here (gh-13; pyproject.toml pins one)."""
    env = {
        k: v for k, v in os.environ.items() if k not in ("NO_MKDOCS_2_WARNING", "DISABLE_MKDOCS_2_WARNING")
    }
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Material for MkDocs" not in proc.stderr and "MkDocs 2.0" not in proc.stderr, proc.stderr[:2000]
    site = tmp_path / "site"
    api = (site / "api" / "index.html").read_text()
    for name in (
        "forward_dynamics",
        "make_controller",
        "slotine_li_parameters",
        "eq60_reference",
        "parse_urdf",
        "point_to_point",
        "simulate_rti",
        "run_study",
        "write_bundle",
    ):
        assert name in api, name  # mkdocstrings rendered the API
    assert (site / "embedding" / "index.html").exists()
    banner = re.search(r'<div class="md-banner', (site / "index.html").read_text())
    assert banner is None  # no announcement bar on the pages either


# ------------------------------------------------------------------ self-contained
#: Folders of the repository and of the package a page may name a file in.
_REPO_FOLDERS = {"docs", "tests", "benchmarks", "tools", "casadi_manip"}
_PACKAGES = {"analysis", "cli", "codegen", "control", "model", "optimal", "report", "simulate", "studies"}
_PATH = re.compile(
    r"(?<![\w/.-])((?:[\w.-]+/)+[\w.-]+\.(?:md|py|urdf|toml|json|csv|c|h|in|yml|txt|png))(?![\w/])"
)


def _pages():
    return [*sorted(DOCS.rglob("*.md")), ROOT / "README.md"]


def test_the_site_refers_to_no_file_outside_the_repository():
    """gh-13: the site named CONVENTIONS.md 17 times and DEVELOPERS.md, neither in the
    repository. Every file a page names in a folder of the repository or of the package
    exists, every project-level Markdown file it names (NAME.md) exists, and every relative
    link of the README resolves."""
    bad = []
    for page in _pages():
        text = page.read_text(encoding="utf-8")
        for path in _PATH.findall(text):
            if path.split("/")[0] not in _REPO_FOLDERS | _PACKAGES:
                continue  # an output (results/report.md, bundle/example.c), not a file of the repository
            if not any((base / path).exists() for base in (page.parent, DOCS, ROOT, ROOT / "casadi_manip")):
                bad.append((page.name, path))
        for name in re.findall(r"\b([A-Z][A-Z_]+\.md)\b", text):
            if not any((base / name).exists() for base in (ROOT, DOCS, page.parent)):
                bad.append((page.name, name))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#\s]+)[^)]*\)", readme):
        if "://" not in target and not (ROOT / target).exists():
            bad.append(("README.md", target))
    assert not bad, bad


def test_the_embedding_page_shows_the_generated_control_loop(tmp_path):
    """docs/embedding.md's loop is an excerpt of the control_loop.c the default bundle writes:
    every line of it (but the ``...`` marks) is in the generated file, in order."""
    import casadi_manip as cm
    from casadi_manip.codegen.bundle import write_bundle

    text = (DOCS / "embedding.md").read_text(encoding="utf-8")
    block = re.search(r"```c\n(.*?)```", text, flags=re.DOTALL).group(1).splitlines()
    generated = (
        (
            write_bundle(
                tmp_path / "bundle", cm.MobileManipulator(), **cm.paper.bundle_scenario("adaptive")
            ).folder
            / "control_loop.c"
        )
        .read_text()
        .splitlines()
    )
    at = 0
    for line in (b for b in block if b.strip() and b.strip() != "..."):
        assert line in generated[at:], line
        at = generated.index(line, at) + 1


# ------------------------------------------------------------------ the API page
def test_the_api_page_lists_every_part_and_every_law_with_its_gains():
    """gh-13: the API page omitted signals, the control laws and their gains, urdf, optimal
    and the Monte Carlo. Each is rendered, and the table of laws names every law of the
    registry with exactly the keyword arguments (the gains) it takes."""
    from casadi_manip.control import CONTROLLERS

    text = (DOCS / "api.md").read_text(encoding="utf-8")
    rendered = set(re.findall(r"^::: (\S+)$", text, flags=re.MULTILINE))
    for module in (
        "simulate.signals",
        "model.urdf",
        "control.registry",
        "control.laws",
        "control.proven",
        "control.observer",
        "control.parameter_adaptive",
        "optimal.point_to_point",
        "optimal.nmpc",
        "optimal.rti",
        "studies.montecarlo",
        "studies.payload",
        "studies.firing",
        "codegen.bundle",
    ):
        assert f"casadi_manip.{module}" in rendered, module
    table = dict(re.findall(r"^\| `(\w+)` \| `control\.\w+` \| (.*) \|$", text, flags=re.MULTILINE))
    assert set(table) == set(CONTROLLERS)
    for name, law in CONTROLLERS.items():
        gains = [p for p in inspect.signature(law).parameters if p != "robot"]
        assert re.findall(r"`(\w+)`", table[name]) == gains, name
        assert f"`{law.__module__.removeprefix('casadi_manip.')}`" in text


#: The public API: every package's ``__all__``, and the modules the API page names as parts of
#: their own (signals, urdf, the Monte Carlo).
_PUBLIC = (
    "casadi_manip",
    "casadi_manip.analysis",
    "casadi_manip.codegen",
    "casadi_manip.control",
    "casadi_manip.model",
    "casadi_manip.optimal",
    "casadi_manip.report",
    "casadi_manip.simulate",
    "casadi_manip.cli",
    "casadi_manip.simulate.signals",
    "casadi_manip.model.urdf",
    "casadi_manip.studies.montecarlo",
)


def _takes_parameters(fn) -> bool:
    try:
        return any(name not in ("self", "cls") for name in inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        return False


def _public_functions():
    """``(qualified name, function)`` of every public function and method (own, not inherited)."""
    seen = {}
    for module_name in _PUBLIC:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            members = [obj] if inspect.isfunction(obj) else []
            if inspect.isclass(obj) and obj.__module__.startswith("casadi_manip"):
                for member_name, member in vars(obj).items():
                    member = getattr(member, "__func__", member)  # staticmethod, classmethod
                    if not member_name.startswith("_") and inspect.isfunction(member):
                        members.append(member)
            for fn in members:
                if fn.__module__.startswith("casadi_manip"):
                    seen[f"{fn.__module__}.{fn.__qualname__}"] = fn
    return sorted(seen.items())


def test_every_public_function_documents_its_parameters():
    """gh-13: numpydoc ``Parameters`` on every public function and method that takes any, each
    parameter named there (``a, b : float`` counts for both; ``*args``/``**kwargs`` as
    ``*args``/``**kwargs`` or without the stars)."""
    functions = _public_functions()
    assert len(functions) > 150
    lacking = []
    for name, fn in functions:
        if not _takes_parameters(fn):
            continue
        doc = inspect.getdoc(fn) or ""
        section = re.search(
            r"^Parameters\n-{3,}\n(.*?)(?:^\w[\w ]*\n-{3,}\n|\Z)", doc, flags=re.DOTALL | re.MULTILINE
        )
        if section is None:
            lacking.append(f"{name}: no Parameters section")
            continue
        named = {
            n.strip().lstrip("*")
            for line in re.findall(r"^(\S[^:\n]*?)(?: :|$)", section.group(1), flags=re.MULTILINE)
            for n in line.split(",")
        }
        params = [p.lstrip("*") for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
        missing = [p for p in params if p not in named]
        if missing:
            lacking.append(f"{name}: {missing} not in Parameters")
    assert not lacking, "\n".join(lacking)


def test_every_numbered_equation_is_in_the_table():
    text = (ROOT / "docs" / "equations.md").read_text()
    import re

    covered = set()
    for a, b in re.findall(r"Eqs?\. (\d+)(?:–(\d+))?", text):
        covered.update(range(int(a), int(b or a) + 1))
    assert covered >= set(range(1, 67)), sorted(set(range(1, 67)) - covered)


def test_robots_tutorial_runs(tmp_path, monkeypatch):
    """The Python of docs/robots.md runs as written (from the repository root)."""
    import re

    text = (ROOT / "docs" / "robots.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    assert len(blocks) >= 3
    monkeypatch.chdir(ROOT)
    code = (
        "\n".join(blocks)
        .replace('"ur5.csv"', repr(str(tmp_path / "ur5.csv")))
        .replace('"panda_run.png"', repr(str(tmp_path / "panda_run.png")))
    )
    namespace: dict = {}
    exec(compile(code, "docs/robots.md", "exec"), namespace)  # noqa: S102
    res, robot = namespace["res"], namespace["robot"]
    assert res.q.shape == (101, 6) and (tmp_path / "ur5.csv").exists()
    # The vendor robots' section: the numbers its table and text give.
    assert (tmp_path / "panda_run.png").exists()
    panda_run = namespace["panda_run"]
    assert abs(np.abs(panda_run.q - panda_run.q_ref).max() - 0.011) < 0.002  # the table's row
    baxter, run = namespace["baxter"], namespace["run"]
    e = np.abs(run.q - run.q_ref)
    left = [i for i, n in enumerate(baxter.joint_names) if n.startswith("left")]
    right = [i for i, n in enumerate(baxter.joint_names) if n.startswith("right")]
    assert 0.01 < e[:, left].max() < 0.05 and e[:, right].max() < 1e-9
    F_hat = run.F_hat[np.searchsorted(run.t, 1.4)]
    np.testing.assert_allclose(F_hat, [0, 0, -20, 0, 0, 0] + [0] * 6, atol=0.05)
    # The payload line of the tutorial is not ignored: 2 kg more needs more torque.
    assert (
        abs(
            namespace["tau_payload"] - robot.inverse_dynamics(robot.q_home, np.full(6, 0.1), np.zeros(6))
        ).max()
        > 1
    )


def test_the_mobile_page_s_whole_body_example_runs(monkeypatch):
    """The whole-body example of docs/mobile.md runs as written and tracks: the tool starts at
    rest under a reference moving at 0.2 m/s, so its error peaks near 0.2 / (w e) = 7 mm and
    has decayed below 1 mm after 1 s (w = 10 rad/s, critically damped)."""
    import re

    text = (ROOT / "docs" / "mobile.md").read_text()
    block = next(
        b for b in re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL) if "simulate_whole_body(" in b
    )
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block, "docs/mobile.md", "exec"), namespace)  # noqa: S102
    run = namespace["run"]
    err = np.linalg.norm(run.e, axis=1)
    assert 0.006 < err.max() < 0.008
    assert err[run.t >= 1.0].max() < 1e-3
