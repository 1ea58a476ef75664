"""The installed package is the source tree: every subpackage is listed in pyproject.toml."""

import os
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _wheel_config():
    """scikit-build-core's wheel settings: the package roots that ship whole, and what they drop."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["scikit-build"]
    return config["wheel"]["packages"], config["wheel"].get("exclude", [])


def _shipped(relative: str, roots, excludes) -> bool:
    import fnmatch

    inside = any(relative == root or relative.startswith(root + "/") for root in roots)
    return inside and not any(fnmatch.fnmatch(relative, pattern) for pattern in excludes)


def test_every_subpackage_is_installed():
    roots, excludes = _wheel_config()
    found = {  # models/ and scenarios/ are symbolic links to the top-level folders: follow them
        str((Path(folder) / "__init__.py").relative_to(ROOT))
        for folder, _, files in os.walk(ROOT / "drake_energy_ctrl", followlinks=True)
        if "__init__.py" in files
    }
    missing = sorted(f for f in found if not _shipped(f, roots, excludes))
    assert "drake_energy_ctrl/stations/fri/__init__.py" in found and missing == [], f"not shipped: {missing}"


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
    roots, excludes = _wheel_config()
    for data in ("drake_energy_ctrl/py.typed", "drake_energy_ctrl/stations/fri/fri_messages.proto",
                 "drake_energy_ctrl/models/iiwa7_r800.sdf", "drake_energy_ctrl/scenarios/scenario1_multi_wall.yaml"):
        assert (ROOT / data).is_file() and _shipped(data, roots, excludes), data
    assert "BSD 3-Clause" in (ROOT / "LICENSE").read_text()
