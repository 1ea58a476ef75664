"""Claims have three verdicts: passed, failed, not exercised (the run never tested it).

Through the command line as a user meets them: the console's ``4 passed, 2 not exercised``, ``metrics.json``'s
``verdict`` and ``verdicts``, and the exit code (a failed claim: 1; ``--strict``: a claim not exercised too).
"""

import json
import subprocess
import sys
from pathlib import Path

from drake_energy_ctrl.analysis.metrics import claims_hold, verdict_counts, verdict_sentence
from drake_energy_ctrl.studies.reproduce import not_exercised

ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = ROOT / "diagrams" / "scenario1_multi_wall.yaml"

PUSHED = """
name: pushed
duration: 1.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
pushes:
  - !CartesianPush {name: push4, link: iiwa_link_4, force: [0, 0, -20], start: 0.2, ramp: 0.1, hold: 0.1, release: 0.1}
claims:
  - !EnergyBound {}
  # Pushed 0.3 mm off and back slowly: not within 0.1 mm 0.05 s after the release, so it fails (it was tested).
  - !ReturnToDesired {release_time: 0.5, tol: 0.0001, bound: 0.05, min_hold: 0.2}
  # Joints 2 and 4 never enter their limit zones: not exercised.
  - !SimultaneousActivity {joints: [2, 4], min_duration: 0.5}
"""


def _simulate(*args):
    return subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", "simulate", *args, "--no-plots", "--quiet"],
                          capture_output=True, text=True, timeout=600)


def test_a_short_healthy_run_is_passed_and_not_exercised_and_strict_refuses_it(tmp_path):
    """Scenario 1 cut at 2 s: the two claims about the walls' return and offset are not exercised, not FAILED."""
    out = tmp_path / "s1"
    r = _simulate(str(SCENARIO1), "--out", str(out), "--duration", "2")
    assert r.returncode == 0, r.stderr
    assert "  4 passed, 2 not exercised\n" in r.stdout
    assert "FAIL" not in r.stdout
    doc = json.loads((out / "metrics.json").read_text())
    verdicts = {c["name"]: c["verdict"] for c in doc["claims"]}
    assert verdicts["return_time"] == verdicts["tracking_offset"] == "not exercised"
    assert doc["verdicts"] == {"passed": 4, "failed": 0, "not exercised": 2}
    assert doc["all_passed"] is False
    r = _simulate(str(SCENARIO1), "--out", str(tmp_path / "strict"), "--duration", "2", "--strict")
    assert r.returncode == 1, r.stderr
    assert "  4 passed, 2 not exercised\n" in r.stdout


def test_a_failed_claim_fails_the_command_and_is_told_apart_from_one_not_exercised(tmp_path):
    scenario = tmp_path / "pushed.yaml"
    scenario.write_text(PUSHED)
    out = tmp_path / "out"
    r = _simulate(str(scenario), "--out", str(out))
    assert r.returncode == 1, r.stderr
    assert "  1 failed, 1 passed, 1 not exercised\n" in r.stdout
    lines = r.stdout.splitlines()
    assert any(line.strip().startswith("FAIL  return_time") for line in lines)
    assert any(line.strip().startswith("NOT EXERCISED  simultaneous_joints") for line in lines)
    doc = json.loads((out / "metrics.json").read_text())
    assert [c["verdict"] for c in doc["claims"]] == ["passed", "failed", "not exercised"]
    assert [c["passed"] for c in doc["claims"]] == [True, False, False]


def test_verdicts_of_metrics_json_records_old_and_new():
    new = [{"passed": True, "verdict": "passed"}, {"passed": False, "verdict": "not exercised", "detail": ""}]
    old = [{"passed": True, "detail": ""}, {"passed": False, "detail": "no approach: nothing entered"}]
    assert verdict_counts(new) == {"passed": 1, "failed": 0, "not exercised": 1}
    assert verdict_sentence(verdict_counts(new)) == "1 passed, 1 not exercised"
    assert claims_hold(new) and not claims_hold(new, strict=True)
    assert not claims_hold([], strict=True) and claims_hold([])
    assert not_exercised(new[1]) and not not_exercised(new[0])
    assert not_exercised(old[1])  # a report of before the verdicts: told from its detail
    assert verdict_counts(old) == {"passed": 1, "failed": 1, "not exercised": 0}


def test_metric_verdicts_on_a_synthetic_run():
    """The same metric, exercised or not, on the synthetic corner run (``tests/synthetic.py``)."""
    from drake_energy_ctrl.analysis import metrics as m

    from synthetic import synthetic_run

    log, model, _ = synthetic_run("corner")
    end = float(log["time"][-1])
    assert m.return_to_desired(log, model, release_time=end + 1.0).verdict == "not exercised"
    with_release = m.return_to_desired(log, model, release_time=float(log["time"][0]) + 0.5 * end)
    assert with_release.verdict in ("passed", "failed") and with_release.exercised
    far = m.reversals(log, model, walls=["C1"], links=["iiwa_link_4"])
    assert far.verdict == "not exercised" and not far.passed  # link 4 never enters C1's zone
    assert m.reversals(log, model, walls=["C1"], links=["iiwa_link_4"],
                       require_approach=False).verdict == "passed"


def test_reproduce_cut_short_says_not_exercised_and_strict_fails_it(tmp_path):
    """``reproduce --duration`` cut before the walls: reversals_walls is not exercised, in the console and report."""
    out = tmp_path / "r"
    r = subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", "reproduce", "--out", str(out), "--scenarios",
                        "1", "--duration", "0.3", "--no-edge", "--quiet", "--strict"],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 1, r.stderr  # --strict: a claim not exercised counts as failed
    runs = [line for line in r.stdout.splitlines() if line.startswith("  scenario 1 ")]
    assert len(runs) >= 4, r.stdout
    for line in runs:
        assert "not exercised: " in line and "reversals_walls" in line.split("not exercised: ")[1], line
        assert "FAILED" not in line, line
    table = [row for row in (out / "report.md").read_text().splitlines() if "`reversals_walls`" in row]
    assert table and all("**FAIL**" not in row and "not exercised" in row for row in table)
