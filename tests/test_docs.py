"""The documentation site builds with ``mkdocs build --strict``: any warning fails (issue 6)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def test_docs_build_strictly(tmp_path):
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=env, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "forward_dynamics" in api  # mkdocstrings rendered the API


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
    code = "\n".join(blocks).replace('"ur5.csv"', repr(str(tmp_path / "ur5.csv")))
    namespace: dict = {}
    exec(compile(code, "docs/robots.md", "exec"), namespace)  # noqa: S102
    res, robot = namespace["res"], namespace["robot"]
    assert res.q.shape == (101, 6) and (tmp_path / "ur5.csv").exists()
    # The payload line of the tutorial is not ignored: 2 kg more needs more torque.
    assert abs(namespace["tau_payload"] - robot.inverse_dynamics(robot.q_home, np.full(6, 0.1), np.zeros(6))).max() > 1
