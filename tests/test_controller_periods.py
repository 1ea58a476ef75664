"""The controller-period study (``controller_periods.py``, ``scripts/controller_periods.py``): its tasks, one short
run through the runner, and the table's verdicts."""

import pytest

from drake_energy_ctrl.studies.controller_periods import PERIOD_FIELD, PERIODS, breaks_first, claim_table, run_study, tasks
from drake_energy_ctrl.studies.reproduce import SCENARIOS, scenario_file


def test_one_task_per_scenario_and_period_with_the_shipped_file():
    ts = tasks()
    assert len(ts) == 16 and len({t["key"] for t in ts}) == 16
    for spec in SCENARIOS:
        mine = [t for t in ts if t["columns"]["scenario_key"] == spec.key]
        assert [t["overrides"][PERIOD_FIELD] for t in mine] == list(PERIODS)
        assert all(t["scenario"] == scenario_file(spec.file).read_text() for t in mine)


def test_a_short_run_through_the_runner_holds_the_command(tmp_path):
    data = run_study(tmp_path, periods=(0.001, 0.005), scenarios={"1"}, duration=0.5, progress=False)
    rows = {r["period_s"]: r for r in data["rows"]}
    assert set(rows) == {0.001, 0.005} and all(r["error"] is None for r in rows.values())
    assert {c["name"] for c in rows[0.005]["claims"]} == {c["name"] for c in rows[0.001]["claims"]} != set()
    # The held command steps only at ticks: at 5 ms each step carries five plant steps of change.
    assert rows[0.005]["loop"]["max_tick_step_Nm"] > 2 * rows[0.001]["loop"]["max_tick_step_Nm"] > 0
    assert (tmp_path / "report.md").read_text().startswith("| scenario | claim | bound | 1 ms | 5 ms |")


def _row(period, passed: dict):
    claims = [{"name": n, "value": 0.01 if ok else -0.002, "bound": 0.0, "unit": "m", "passed": ok, "relation": ">",
               "detail": ""} for n, ok in passed.items()]
    loop = {"peak_torque_Nm": 1.0, "max_tick_step_Nm": 0.1, "drive_clipped_s": 0.0, "saturated_s": 0.0}
    return {"scenario_key": "1", "scenario_title": "walls", "period_s": period, "claims": claims, "loop": loop}


def test_the_table_says_what_breaks_first():
    rows = [_row(0.001, {"held": True, "breaks": True, "never": False}),
            _row(0.005, {"held": True, "breaks": True, "never": False}),
            _row(0.010, {"held": True, "breaks": False, "never": False})]
    assert breaks_first(rows, (0.001, 0.005, 0.010)) == {"1": (0.010, ["breaks"])}
    lines = claim_table({"periods_s": [0.001, 0.005, 0.010], "rows": rows})
    (breaks,) = [line for line in lines if line.startswith("| 1 | breaks |")]
    assert breaks.split("|")[4:7] == [" PASS 10.0 mm ", " PASS 10.0 mm ", " **FAIL** -2.0 mm "]
    assert "- Scenario 1 (walls): first to break at 10 ms: breaks." in lines
    rows[2]["claims"][1]["passed"] = True
    assert breaks_first(rows, (0.001, 0.005, 0.010)) == {"1": None}


@pytest.mark.parametrize("argv, line", [
    (["--periods", "0.0015"], "error: --periods: must be a whole number of plant steps"),
    (["--scenarios", "1,7"], "error: --scenarios: the paper's scenarios are 1, 2, 3, 4"),
])
def test_the_script_refuses_bad_options_with_exit_2(capsys, argv, line, tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "controller_periods.py"
    spec = importlib.util.spec_from_file_location("controller_periods_script", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--out", str(tmp_path / "o"), *argv]) == 2
    assert capsys.readouterr().err.strip().startswith(line)
    assert not (tmp_path / "o").exists()
