"""Every example runs: each script of examples/ with a short duration, and the notebook with nbclient.

Each script runs as a user would run it, in a child process from an empty
working folder (its outputs land there), and must exit 0 and print what it says
it prints.  The notebook is executed cell by cell on a real ipykernel.
"""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))
DURATION = "0.3"  # simulated seconds: enough for every part of a run to execute

#: What each of this folder's own scripts must print (another script only has to exit 0).
EXPECTED = {
    "01_simulate.py": ["scenario1_multi_wall: 0.300 s simulated, status completed", "min_wall_distance"],
    "03_fri_station.py": ["over FRI: 0.300 s", "min_wall_distance"],
    "04_analyse_log.py": ["C1: closest", "C2: closest", "E_total peak", "analysis.png"],
}


def _marks(path):
    return [pytest.mark.fri] if "fri" in path.name else []


def test_the_examples_are_there():
    assert {p.name for p in SCRIPTS} >= set(EXPECTED)
    assert (EXAMPLES / "05_tour.ipynb").is_file()


@pytest.mark.parametrize("script", [pytest.param(p, id=p.name, marks=_marks(p)) for p in SCRIPTS])
def test_example_script_runs(script, tmp_path):
    done = subprocess.run([sys.executable, str(script), "--duration", DURATION], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{script.name} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    for text in EXPECTED.get(script.name, []):
        assert text in done.stdout, f"{script.name} did not print {text!r}:\n{done.stdout}"
    if script.name == "04_analyse_log.py":
        assert (tmp_path / "out" / "example_04" / "analysis.png").stat().st_size > 1000


def test_example_script_refuses_a_bad_duration(tmp_path):
    # argparse's one-line error and exit status 2, before anything is built.
    done = subprocess.run([sys.executable, str(EXAMPLES / "01_simulate.py"), "--duration", "soon"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "invalid float value: 'soon'" in done.stderr


def test_tour_notebook_runs(tmp_path, monkeypatch):
    import nbclient
    import nbformat

    monkeypatch.setenv("DRAKE_ENERGY_CTRL_EXAMPLE_DURATION", DURATION)
    notebook = nbformat.read(EXAMPLES / "05_tour.ipynb", as_version=4)
    client = nbclient.NotebookClient(notebook, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    text = "".join(output.get("text", "") for cell in notebook.cells if cell.cell_type == "code"
                   for output in cell.get("outputs", []))
    assert "scenario1_multi_wall - 2 walls: ['C1', 'C2']" in text
    assert "peak E_total" in text
    assert "min_wall_distance:" in text and " -> " in text  # the run with the wall moved
