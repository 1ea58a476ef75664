"""The installed package is the source tree: every subpackage is listed in pyproject.toml."""

import os
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_installed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {  # models/ and scenarios/ are symbolic links to the top-level folders: follow them
        ".".join(Path(folder).relative_to(ROOT).parts)
        for folder, _, files in os.walk(ROOT / "drake_energy_ctrl", followlinks=True)
        if "__init__.py" in files
    }
    assert found == listed, f"not in pyproject.toml: {sorted(found - listed)}; listed but absent: {sorted(listed - found)}"
