"""Export casadi_kin_dyn's ``aba``, ``rnea`` and ``crba`` of URDF files as serialized CasADi Functions.

Run with the python of the environment that has the ``cmeel-casadi-kin-dyn`` wheel
(its own CasADi; it cannot share casadi-manip's), not casadi-manip's:

    CKD_PYTHON benchmarks/ckd_export.py OUT_DIR ROBOT.urdf [ROBOT.urdf ...]

For each ``ROBOT.urdf`` it writes ``OUT_DIR/ROBOT.aba.casadi``, ``ROBOT.rnea.casadi``
and ``ROBOT.crba.casadi`` (``Function.serialize()``; ``casadi.Function.deserialize``
reads them in a newer CasADi) and prints one JSON object: the CasADi and
casadi_kin_dyn versions and, per file, the joint names in casadi_kin_dyn's order and
``nq``/``nv``.  The model is fixed-base with Pinocchio's default gravity
``(0, 0, -9.81)``; inertias are the URDF's numbers, folded into the expressions.

This file imports nothing of casadi-manip or of the benchmark suite.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

_MARK = "CKD_EXPORT_REEXEC"


def _import_ckd():
    """``(casadi, casadi_kin_dyn.casadi_kin_dyn)``; the cmeel wheels put ``libcasadi`` in
    ``cmeel.prefix/lib``, which the loader may not search: then run again with it on
    ``LD_LIBRARY_PATH``."""
    try:
        import casadi
        import casadi_kin_dyn.casadi_kin_dyn as ckd
    except ImportError:
        spec = importlib.util.find_spec("casadi")
        if spec is None or spec.origin is None or os.environ.get(_MARK):
            raise
        lib = str(Path(spec.origin).resolve().parents[3])  # cmeel.prefix/lib/pythonX.Y/site-packages/casadi
        env = dict(os.environ, **{_MARK: "1"})
        env["LD_LIBRARY_PATH"] = os.pathsep.join(filter(None, [lib, env.get("LD_LIBRARY_PATH")]))
        os.execve(sys.executable, [sys.executable, *sys.argv], env)
    return casadi, ckd


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    casadi, ckd = _import_ckd()
    out = Path(argv[0])
    out.mkdir(parents=True, exist_ok=True)
    try:
        from importlib.metadata import version

        ckd_version = version("cmeel-casadi-kin-dyn")
    except Exception:  # noqa: BLE001 - the version is information only
        ckd_version = "unknown"
    report = {"casadi": casadi.__version__, "casadi_kin_dyn": ckd_version, "robots": {}}
    for path in map(Path, argv[1:]):
        kd = ckd.CasadiKinDyn(path.read_text())
        for name in ("aba", "rnea", "crba"):
            (out / f"{path.stem}.{name}.casadi").write_text(getattr(kd, name)().serialize())
        names = [n for n in kd.joint_names() if n != "universe"]
        report["robots"][path.stem] = {"joint_names": names, "nq": kd.nq(), "nv": kd.nv()}
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
