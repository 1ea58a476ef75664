"""The docs say what the repository does: the layer table, the README's commands, no files cited from outside.

(The site itself is built with warnings as errors by CI:
``sphinx-build -W --keep-going -b html docs docs/_build/html``.)
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drake_energy_ctrl"


def _enforced_layers() -> dict[str, int]:
    """LAYERS of tests/test_layers.py, read without importing it."""
    tree = ast.parse((ROOT / "tests" / "test_layers.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "LAYERS" for t in node.targets):
            return {k: v for k, v in ast.literal_eval(node.value).items() if k and not k.startswith("_")}
    raise AssertionError("tests/test_layers.py has no LAYERS")


def test_the_layer_table_of_the_developer_guide_is_the_one_the_import_test_enforces():
    text = (ROOT / "docs" / "dev" / "layers.md").read_text()
    documented = {m.group(2): int(m.group(1)) for m in re.finditer(r"^\| (\d) \| `(\w+)` \|", text, re.M)}
    assert documented == _enforced_layers()
    folders = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file() and not p.is_symlink()}
    folders |= {p.stem for p in PACKAGE.glob("*.py") if not p.stem.startswith("_")}
    assert folders == set(documented)


def test_the_readme_is_a_front_door_whose_test_command_ci_runs():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 300
    commands = re.findall(r"^(python3 -m venv .+)$", readme, re.M)
    assert len(commands) == 2, commands
    assert "drake-energy-ctrl simulate diagrams/scenario1_multi_wall.yaml --out out/scenario1" in commands[0]
    assert commands[1] == "python3 -m venv .venv && .venv/bin/pip install '.[test]' && .venv/bin/python -m pytest"
    assert commands[1] in (ROOT / ".ci" / "run").read_text()


def test_no_file_outside_the_repository_is_cited():
    # The design notes the project was written from are not part of it: cite the paper's equations or files here.
    outside = re.compile(r"controller\.md|experiments\.md|fri_protocol\.md|style\.md|layout\.md|shared/design|"
                         r"fact sheet|/work/|iiwa7_r800_parameters", re.I)
    places = [ROOT / "README.md", ROOT / "CHANGELOG.md", *ROOT.glob("docs/**/*.md"), *ROOT.glob("docs/**/*.py"),
              *PACKAGE.rglob("*.py"), *PACKAGE.rglob("*.proto"), *ROOT.glob("diagrams/**/*.yaml"),
              *ROOT.glob("models/*.sdf"), *ROOT.glob("examples/*"), *ROOT.glob("scripts/*.py"),
              *(p for p in ROOT.glob("tests/*.py") if p.name != "test_docs.py")]
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}" for p in places if p.is_file() and "_build" not in p.parts
             for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1) if outside.search(line)]
    assert found == []


def _render(rst: str):
    docutils = __import__("pytest").importorskip("docutils")  # the docs extra; CI's docs build installs it
    import sys

    from docutils.core import publish_doctree
    from docutils.parsers.rst import directives

    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import pydrake_system
    finally:
        sys.path.pop(0)
    directives.register_directive("pydrake_system", pydrake_system.PydrakeSystem)
    return docutils, publish_doctree(rst, settings_overrides={"report_level": 5, "halt_level": 5})


def test_a_pydrake_system_block_renders_as_a_port_table():
    from drake_energy_ctrl.control.terms.energy_scaler import EnergyScaler

    doc = EnergyScaler.__doc__
    block = doc[doc.index(".. pydrake_system::"):]
    block = block[:block.index("\n\n", block.index("output_ports"))]
    docutils, tree = _render("\n".join(line[4:] if line.startswith("    ") else line for line in block.splitlines()))
    tables = list(tree.findall(docutils.nodes.table))
    assert len(tables) == 1
    cells = [entry.astext().split("\n\n") for entry in tables[0].findall(docutils.nodes.entry)][3:]
    assert cells == [["kinematics", "potential_energy", "E_max_scale (optional)"], ["EnergyScaler"],
                     ["lambda", "kinetic_energy", "E_total"]]


def test_a_malformed_pydrake_system_block_is_a_warning():
    docutils, tree = _render(".. pydrake_system::\n\n    name: X\n    inputs: [a]\n")
    messages = [m.astext() for m in tree.findall(docutils.nodes.system_message)]
    assert not list(tree.findall(docutils.nodes.table))
    assert any("pydrake_system: unknown keys ['inputs']" in m for m in messages), messages


def test_the_cli_page_shows_the_commands_own_help():
    # docs/user/cli.md holds each command's --help; scripts/cli_help.py rewrites it when an option changes.
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "cli_help.py"), "--check"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


#: The issue's "no module over ~500 lines": the limit with its tilde.
MAX_MODULE_LINES = 510


def _modules() -> list[str]:
    """Every public module of the package, dotted (``__init__`` as its package; ``_*``, ``__main__`` and the
    protobuf modules generated from the ``.proto`` files left out)."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        if rel.name == "__main__" or rel.name.endswith("_pb2") or (rel.name.startswith("_") and rel.name != "__init__"):
            continue
        names.append(".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts))
    return names


def test_every_module_is_in_the_api_reference():
    text = "\n".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md"))
    documented = set(re.findall(r"^\.\. automodule:: ([\w.]+)\s*$", text, re.M))
    missing = [m for m in _modules() if m not in documented]
    assert not missing, f"modules without an automodule block in docs/api/: {missing}"
    def exists(name: str) -> bool:
        path = ROOT.joinpath(*name.split("."))
        return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()

    assert all(exists(m) for m in documented), "docs/api/ names modules that do not exist"


def test_no_module_is_over_about_500_lines():
    sizes = {
        str(p.relative_to(ROOT)): len(p.read_text().splitlines())
        for p in PACKAGE.rglob("*.py")
        if not p.stem.endswith("_pb2")  # generated from the .proto files
    }
    assert len(sizes) > 100
    over = {p: n for p, n in sizes.items() if n > MAX_MODULE_LINES}
    assert not over, f"split these by concern (docs/dev/layers.md): {over}"
