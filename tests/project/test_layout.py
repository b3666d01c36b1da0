"""The package layout is the architecture: each layer imports only the layers before it,
and there are no import cycles (issue 9)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "casadi_manip"

#: Layers in order: a module may import its own layer and the ones before it.
LAYERS = [
    "model",
    "analysis",
    "control",
    "simulate",
    "codegen",
    "optimal",
    "paper",
    "report",
    "studies",
    "cli",
]
#: The generic core: it knows nothing of the paper (issue 18).
GENERIC = ["model", "analysis", "control", "simulate", "codegen", "optimal"]
#: Shared private helpers, below every layer.
BASE = {"_budget", "_checks", "_output"}
#: The upward arrows, each taken lazily at call time (inside a method, never at import):
#: ``model.compiled()`` is a convenience that hands the model to ``codegen.compiled.CompiledRobot``;
#: ``SimulationResult.plot()`` and ``PointToPointResult.plot()`` hand the result to
#: ``report.plots``.
ALLOWED = {("model", "codegen"), ("simulate", "report"), ("optimal", "report")}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "casadi_manip" or len(parts) == 1:
        return None
    return parts[1]


def _imports(path: Path):
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    package = parts[:-1]  # the package of a module and of an __init__ alike
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from .. import x: x may be a module
                    for alias in node.names:
                        yield node.lineno, f"{target}.{alias.name}"
                    continue
                yield node.lineno, target
            elif node.module:
                yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name


def test_layers_import_only_downwards():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent)
        own = rel.parts[1] if len(rel.parts) > 2 else None
        if own not in LAYERS:
            continue
        for line, target in _imports(path):
            layer = _layer(target)
            if layer is None or layer in BASE or layer not in LAYERS or layer == own:
                continue
            if LAYERS.index(layer) > LAYERS.index(own) and (own, layer) not in ALLOWED:
                bad.append(f"{rel}:{line} imports {target} ({own} may not use {layer})")
    assert not bad, "\n".join(bad)


def test_codegen_does_not_know_the_studies():
    hits = [
        f"{p.name}:{line}"
        for p in (PACKAGE / "codegen").rglob("*.py")
        for line, t in _imports(p)
        if _layer(t) == "studies"
    ]
    assert not hits


def test_the_generic_core_does_not_know_the_paper():
    """gh-18: no module of the generic layers imports ``casadi_manip.paper``, not even for type
    hints (which use the ``model.dynamics`` protocol) nor inside a function."""
    hits = [
        f"{p.relative_to(PACKAGE.parent)}:{line} imports {t}"
        for layer in GENERIC
        for p in sorted((PACKAGE / layer).rglob("*.py"))
        for line, t in _imports(p)
        if _layer(t) == "paper"
    ]
    assert not hits, "\n".join(hits)


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level_imports(path: Path, modules: set[str]):
    """Modules imported when ``path`` is imported: module-level statements only (not inside
    functions, not under ``if TYPE_CHECKING``)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        if isinstance(node, ast.ImportFrom) and node.level:
            parts = package.split(".")
            base = ".".join(parts[: len(parts) - node.level + 1])
            target = f"{base}.{node.module}" if node.module else base
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in modules]
            yield from subs or [target]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("casadi_manip"):
            yield node.module


def test_no_import_cycles():
    """No module imports, at import time, a module that imports it back (through any chain)."""
    paths = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {
        m: {t for t in _top_level_imports(p, set(paths)) if t in paths and t != m} for m, p in paths.items()
    }
    # A package's __init__ re-exports its submodules; a submodule must not import its own package back.
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                cycles.append(" -> ".join([*stack[stack.index(t) :], t]))
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "\n".join(cycles)
