"""Shipped scenario names resolve to the checkout the command runs from, so an edit of ``diagrams/*.yaml`` takes.

A checkout is a folder with this project's ``pyproject.toml`` and ``diagrams/``; here one is made in a temporary
folder, apart from wherever the package is installed, and a shipped name is resolved from it in a fresh process.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = ("import logging\nlogging.basicConfig(level=logging.INFO, format='%(levelname)s %(message)s')\n"
         "from drake_energy_ctrl.studies.reproduce import scenario_file\n"
         "from drake_energy_ctrl.config import load_scenario\n"
         "path = scenario_file('scenario1_multi_wall.yaml')\n"
         "print(path, load_scenario(path).controller.E_max)\n")


def _resolve(cwd):
    return subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=300, cwd=cwd)


def test_an_edit_in_the_checkout_takes_and_a_note_says_which_copy(tmp_path):
    checkout = tmp_path / "checkout"
    (checkout / "diagrams").mkdir(parents=True)
    (checkout / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text())
    text = (ROOT / "diagrams" / "scenario1_multi_wall.yaml").read_text()
    assert "  E_max: 2.0" in text
    (checkout / "diagrams" / "scenario1_multi_wall.yaml").write_text(text.replace("  E_max: 2.0", "  E_max: 1.25"))
    r = _resolve(checkout)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(checkout / "diagrams" / "scenario1_multi_wall.yaml"), "1.25"]
    notes = [line for line in r.stderr.splitlines() if "shipped scenarios are read" in line]
    assert len(notes) == 1 and f"read from this checkout's {checkout / 'diagrams'}/" in notes[0]


def test_outside_a_checkout_the_installed_copy_is_used_silently(tmp_path):
    r = _resolve(tmp_path)
    assert r.returncode == 0, r.stderr
    path, e_max = r.stdout.split()
    assert Path(path).parent.name == "scenarios" and e_max == "2.0"
    assert "shipped scenarios are read" not in r.stderr
