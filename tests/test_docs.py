"""The docs say what the repository does: the layer table, the README's commands, no files cited from outside.

(The site itself is built with warnings as errors by CI:
``sphinx-build -W --keep-going -b html docs docs/_build/html``.)
"""

import ast
import re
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
