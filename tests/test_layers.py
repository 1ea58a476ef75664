"""The package's folders are its layers: every import goes down a layer or stays in its own, and none forms a cycle.

The graph is built from every ``import`` statement of every module, those inside
functions included (a function-level import hides a cycle from the module graph,
it does not remove it).  The layers are listed in ``drake_energy_ctrl/__init__.py``
and in the developer guide.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "drake_energy_ctrl"
NAME = PACKAGE.name

#: Top-level part of the package -> its layer (a module may import its own layer or lower ones).
LAYERS = {
    "": 0, "_moved": 0, "common": 0, "kernels": 0,
    "robot": 1, "constraints": 1,
    "control": 2, "stations": 2, "people": 2,
    "viz": 3, "config": 3,
    "wiring": 4,
    "analysis": 5,
    "studies": 6, "fri_sim": 6,
    "cli": 7,
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imported(module: str, path: Path, known) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its body."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                if path.name != "__init__.py":
                    base = base[:-1]
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module
            names = [stem] + [f"{stem}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            parts = name.split(".")
            for i in range(len(parts), 0, -1):  # the longest prefix that is a module of the package
                candidate = ".".join(parts[:i])
                if candidate in known:
                    found.add(candidate)
                    break
    found.discard(module)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imported(m, p, modules) for m, p in modules.items()}


def _layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else ""
    return LAYERS[top]


def _cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_every_part_of_the_package_has_a_layer():
    tops = {p.name if p.is_dir() else p.stem for p in PACKAGE.iterdir()
            if (p.is_dir() and (p / "__init__.py").exists() and not p.is_symlink()) or p.suffix == ".py"}
    tops.discard("__init__")
    assert tops == set(LAYERS) - {""}


def test_no_import_cycle_counting_function_level_imports():
    assert _cycles(_graph()) == []


def test_imports_go_down_the_layers():
    upward = sorted(f"{m} (layer {_layer(m)}) imports {d} (layer {_layer(d)})"
                    for m, deps in _graph().items() for d in deps if _layer(d) > _layer(m))
    assert upward == []


@pytest.mark.parametrize("source, expected", [
    ("import {p}.cli\n", {"cli"}),
    ("def f():\n    from {p}.studies import run\n", {"studies", "studies.run"}),
    ("def f():\n    from {p}.analysis.metrics.core import Claim\n", {"analysis.metrics.core"}),
])
def test_a_function_level_import_is_an_edge_that_can_go_up(tmp_path, source, expected):
    # The checks above can fail: a module of layer 1 importing these, even inside a function, goes up.
    path = tmp_path / "probe.py"
    path.write_text(source.format(p=NAME))
    probe = f"{NAME}.robot.probe"
    found = _imported(probe, path, _modules())
    assert found == {f"{NAME}.{e}" for e in expected}
    assert all(_layer(d) > _layer(probe) for d in found)


def test_a_cycle_is_found():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
