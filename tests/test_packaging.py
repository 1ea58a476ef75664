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


def test_version_is_one_number_everywhere():
    import subprocess
    import sys

    import drake_energy_ctrl

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert drake_energy_ctrl.__version__ == declared
    shown = subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", "--version"],
                           capture_output=True, text=True, check=True).stdout.split()
    assert shown == ["drake-energy-ctrl", declared]
    assert f"## {declared}" in (ROOT / "CHANGELOG.md").read_text()


def test_typed_marker_and_license_ship():
    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "py.typed" in package_data["drake_energy_ctrl"]
    assert (ROOT / "drake_energy_ctrl" / "py.typed").is_file()
    assert "BSD 3-Clause" in (ROOT / "LICENSE").read_text()
