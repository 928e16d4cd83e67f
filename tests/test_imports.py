"""The package's modules import one another without a circle, counting imports inside
functions too (a local import must not be what holds a circle open); imports for type
checkers only do not count. usv_envs imports neither baselines nor training."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, package: str) -> set[str]:
    """The modules of ``package`` that ``path`` imports at run time."""
    tree = ast.parse(path.read_text())
    typing_only = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only |= {id(n) for n in ast.walk(node)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {name for name in found if name.split(".")[0] == package}


def _graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules it imports. ``from pkg import module`` is an edge to the module;
    an edge to a package a module lies in is left out (Python runs a package's __init__
    before any of its modules, whoever imports them)."""
    files = sorted((ROOT / package).rglob("*.py"))
    modules = {_module_name(f): f for f in files}
    graph = {}
    for name, f in modules.items():
        found = _imports(f, package) & set(modules)
        submodules = {m for m in found if m.rsplit(".", 1)[0] in found}
        found -= {m.rsplit(".", 1)[0] for m in submodules}  # pkg of "from pkg import module"
        ancestors = {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)}
        graph[name] = found - ancestors - {name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


@pytest.mark.parametrize("package", ["usv_envs", "training", "baselines"])
def test_no_import_circle(package):
    cycle = _cycle(_graph(package))
    assert cycle is None, " -> ".join(cycle)


def test_usv_envs_imports_neither_baselines_nor_training():
    for path in (ROOT / "usv_envs").rglob("*.py"):
        assert not (_imports(path, "baselines") | _imports(path, "training")), path


def test_one_env_step_enters_at_most_five_plumbing_files():
    """A warm env step (its kernels run as Python) enters the laws, the term rows and at most
    five other files of the package, in each configuration ``python -m
    benchmarks.step_files`` (the command of docs/architecture.md) traces."""
    import re
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.step_files"], cwd=ROOT, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    counts = [int(n) for n in re.findall(r"^  plumbing: (\d+) files$", out.stdout, re.M)]
    assert len(counts) == 3 and max(counts) <= 5, out.stdout
    assert "core/advance.py" in out.stdout and "terms/rows.py" in out.stdout


# The package's layers, bottom first (docs/architecture.md#layers): a module imports only
# from its own layer or those below it.
LAYERS = (
    ("jit",),
    ("model",),
    ("config_checks",),
    ("core",),
    ("terms",),
    ("scenarios",),
    ("envs", "rendering"),
    ("registration", "formation_v0"),
    ("",),  # usv_envs/__init__.py
)


def _layer(module: str) -> int:
    part = module.split(".")[1] if "." in module else ""
    return next(k for k, names in enumerate(LAYERS) if part in names)


def test_dependencies_point_down_the_layers():
    upward = [
        f"{module} -> {target}"
        for module, targets in sorted(_graph("usv_envs").items())
        for target in sorted(targets)
        if _layer(target) > _layer(module)
    ]
    assert not upward, upward
