"""The runner, sweeps and tuning on real Dask: a LocalCluster, and a scheduler and worker started as processes.

Every run is scenario 1 cut to a few tenths of a second, so each test stays
within seconds of simulation; the networked ones use 127.0.0.1 only.
"""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from drake_energy_ctrl.cli import main  # noqa: E402
from drake_energy_ctrl.studies.runner import JOURNAL, Engine, read_table, run_tasks  # noqa: E402
from drake_energy_ctrl.studies.sweep import run_sweep  # noqa: E402
from drake_energy_ctrl.studies.tune import tune  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: Columns that depend on the machine, not on the run.
_TIMING = {"wall_time_s", "sim_wall_time_s", "worker", "traceback"}

SPEC = """
name: tiny
scenario: {scenario}
duration: 0.3
parameters:
  - {{path: wall_field.stiffness, grid: [5.0, 20.0]}}
  - {{path: wall_field.activation_distance, grid: {ad}}}
seeds: {seeds}
q0_noise: 0.02
metrics: [min_wall_distance, max_E_total, tracking_error, peak_torque]
keep_logs: {keep}
"""


def _spec(tmp_path: Path, name="spec.yaml", ad="[0.05]", seeds="[3, 4]", keep="false") -> Path:
    """Four runs: two stiffnesses x two seeded start poses (by default)."""
    path = tmp_path / name
    path.write_text(SPEC.format(scenario=ROOT / "diagrams" / "scenario1_multi_wall.yaml", ad=ad, seeds=seeds,
                                keep=keep))
    return path


def _comparable(rows):
    return {r["key"]: {k: v for k, v in r.items() if k not in _TIMING} for r in rows}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The tiny sweep run serially in this process: the reference table."""
    tmp = tmp_path_factory.mktemp("serial")
    summary = run_sweep(_spec(tmp), tmp / "out", engine=Engine(workers=0), progress=False)
    return summary, read_table(tmp / "out")


def test_serial_sweep_measures_every_point(serial):
    summary, table = serial
    assert summary["executed"] == 4 and summary["failed"] == 0
    assert sorted((r["wall_field.stiffness"], r["seed"]) for r in table) == [(5.0, 3), (5.0, 4), (20.0, 3), (20.0, 4)]
    for r in table:
        assert r["error"] is None and r["safe"] is True
        assert 0 < r["min_wall_distance"] < 0.2 and r["max_E_total"] > 0 and r["peak_torque"] > 0
    # The seeded start-pose offset makes the runs differ: the table measures something.
    assert len({r["tracking_error"] for r in table}) > 1 and len({r["peak_torque"] for r in table}) > 1


def test_local_cluster_gives_the_serial_table(serial, tmp_path):
    _, reference = serial
    summary = run_sweep(_spec(tmp_path), tmp_path / "out", engine=Engine(workers=2), progress=False)
    table = read_table(tmp_path / "out")
    assert summary["executed"] == 4
    workers = {r["worker"] for r in table}
    assert all(w.split(":")[1] != str(os.getpid()) for w in workers), "the rows must come from worker processes"
    assert _comparable(table) == _comparable(reference)


def test_resume_skips_the_finished_rows(tmp_path):
    spec = _spec(tmp_path, keep="true")
    out = tmp_path / "out"
    first = run_sweep(spec, out, engine=Engine(workers=0), progress=False)
    assert first["executed"] == 4
    # An interruption after two rows: the journal keeps them, the last line half written.
    lines = (out / JOURNAL).read_text().splitlines()
    (out / JOURNAL).write_text("\n".join(lines[:2]) + "\n" + lines[2][:40])
    kept = [json.loads(line)["key"] for line in lines[:2]]
    stamps = {r["key"]: (out / "runs" / r["key"] / "log.npz").stat().st_mtime_ns for r in first["rows"]}
    again = run_sweep(spec, out, engine=Engine(workers=0), resume=True, progress=False)
    assert (again["executed"], again["resumed"]) == (2, 2)
    for key, stamp in stamps.items():
        rerun = (out / "runs" / key / "log.npz").stat().st_mtime_ns != stamp
        assert rerun == (key not in kept), f"{key}: {'ran again' if rerun else 'was not run'}"
    assert _comparable(read_table(out)) == _comparable(first["rows"])
    # Nothing left to do: nothing runs.
    assert run_sweep(spec, out, engine=Engine(workers=0), resume=True, progress=False)["executed"] == 0
    # A changed spec: the points whose values changed run again, under the same keys.
    spec.write_text(spec.read_text().replace("grid: [5.0, 20.0]", "grid: [5.0, 30.0]"))
    changed = run_sweep(spec, out, engine=Engine(workers=0), resume=True, progress=False)
    assert (changed["executed"], changed["resumed"]) == (2, 2)
    assert sorted(r["wall_field.stiffness"] for r in read_table(out)) == [5.0, 5.0, 30.0, 30.0]


def test_a_raising_task_is_a_row_with_its_error(tmp_path):
    # activation_distance 0.0005 is below d_min (1 mm): the scenario refuses it inside the task.
    spec = _spec(tmp_path, ad="[0.05, 0.0005]", seeds="[3]")
    summary = run_sweep(spec, tmp_path / "out", engine=Engine(workers=2), progress=False)
    table = read_table(tmp_path / "out")
    assert len(table) == 4 and summary["failed"] == 2
    for r in table:
        if r["wall_field.activation_distance"] == 0.0005:
            assert "activation_distance" in r["error"] and r.get("min_wall_distance") is None
        else:
            assert r["error"] is None and r["min_wall_distance"] > 0


def test_an_unknown_task_function_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(AttributeError):
        run_tasks("drake_energy_ctrl.studies.sweep_task:no_such_function", [{"key": "a"}], tmp_path, engine=Engine(workers=0))
    assert not (tmp_path / JOURNAL).exists() or not (tmp_path / JOURNAL).read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sweep_on_a_scheduler_and_a_worker_started_as_processes(serial, tmp_path):
    _, reference = serial
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                       str(port), "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        deadline = time.monotonic() + 120
        while True:  # the scheduler takes a moment to listen
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(1, timeout=120)
                break
            except OSError:
                if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                    raise
                time.sleep(0.5)
        summary = run_sweep(_spec(tmp_path), tmp_path / "out", engine=Engine(scheduler=address), progress=False)
        table = read_table(tmp_path / "out")
        assert summary["executed"] == 4
        assert all(r["worker"].split(":")[1] != str(os.getpid()) for r in table)
        assert _comparable(table) == _comparable(reference)
    finally:
        for p in reversed(procs):
            p.kill()
            p.wait(timeout=30)


TUNE_SCENARIO = """
name: tune_probe
description: an 8 cm move along y right from the start, the arm's body into the zone of a wall at y = 0.16 m
duration: 0.5
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
controller:
  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]
walls:
  - name: side
    shape: !Plane {point: [0.0, 0.16, 0.0], normal: [0.0, -1.0, 0.0]}
trajectory:
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 0.4, position: [0.416, 0.08, 0.718]}
"""

TUNE_SPEC = """
name: tiny_tune
scenarios: [probe.yaml]
parameters:
  - {path: "controller.Kt[1][1]", grid: [500.0, 1000.0, 2000.0]}
  - {path: wall_field.stiffness, grid: [5.0, 20.0]}
objective: tracking_error
search: {samples: 2, seed: 1, refine_rounds: 6}
"""


def test_tune_finds_the_best_of_its_grid(tmp_path):
    (tmp_path / "probe.yaml").write_text(TUNE_SCENARIO)
    (tmp_path / "tune.yaml").write_text(TUNE_SPEC)
    # The known best: every point of the grid, swept serially.
    (tmp_path / "sweep.yaml").write_text(
        "scenario: probe.yaml\nparameters:\n  - {path: 'controller.Kt[1][1]', grid: [500.0, 1000.0, 2000.0]}\n"
        "  - {path: wall_field.stiffness, grid: [5.0, 20.0]}\nmetrics: [tracking_error]\n")
    grid = run_sweep(tmp_path / "sweep.yaml", tmp_path / "grid", engine=Engine(workers=0), progress=False)["rows"]
    safe = [r for r in grid if r["safe"] and r["error"] is None]
    assert len(safe) == 6 and len({r["tracking_error"] for r in safe}) > 1
    known = min(safe, key=lambda r: r["tracking_error"])
    result = tune(tmp_path / "tune.yaml", tmp_path / "out", engine=Engine(workers=0), progress=False)
    assert result["best_values"] == [known["controller.Kt[1][1]"], known["wall_field.stiffness"]]
    assert result["best"]["objective"] == pytest.approx(known["tracking_error"], rel=1e-12)
    assert sum(c["round"] == 0 for c in result["candidates"]) == 2  # it searched from 2 samples, not enumerated
    best_file = tmp_path / "out" / "best_probe.yaml"
    from drake_energy_ctrl.config import load_scenario

    tuned = load_scenario(best_file)
    assert tuned.controller.Kt[1][1] == known["controller.Kt[1][1]"]
    assert tuned.wall_field.stiffness == known["wall_field.stiffness"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "scenario file (Table I)" in report and "`controller.Kt[1][1]` | 2000 |" in report


def test_bad_sweep_spec_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"scenario: {ROOT / 'diagrams' / 'scenario1_multi_wall.yaml'}\n"
                   "parameters:\n  - {path: wall_field.stifness, grid: [1.0]}\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "wall_field.stifness" in err[0] and "did you mean 'stiffness'" in err[0], err
    bad.write_text("scenario: x.yaml\nparameters:\n  - {path: 'walls[', grid: [1.0]}\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "parameters[0].path" in err[0], err


def test_reproduce_runs_its_jobs_on_the_runner(tmp_path):
    from drake_energy_ctrl.studies.reproduce import CONTROLLERS, FRICTIONS, reproduce

    serial = reproduce(tmp_path / "serial", scenarios=["1"], duration=0.3, edge=False, jobs=1, progress=False)
    dask = reproduce(tmp_path / "dask", scenarios=["1"], duration=0.3, edge=False, jobs=2, progress=False)

    def claims(data):
        return {(r["key"], r["friction"], r["controller"]): [(c["name"], c["value"], c["passed"]) for c in r["claims"]]
                for r in data["runs"]}

    assert set(claims(serial)) == {("1", f, c) for f in FRICTIONS for c in CONTROLLERS}
    assert claims(dask) == claims(serial)
    assert (tmp_path / "dask" / "scenario1_multi_wall" / "published" / "paper" / "metrics.json").exists()


def test_the_shipped_specs_load():
    from drake_energy_ctrl.studies.sweep import SweepSpec, load_spec, points
    from drake_energy_ctrl.studies.tune import TuneSpec, _initial

    sweep = load_spec(ROOT / "diagrams" / "sweeps" / "wall_field.yaml", SweepSpec)
    assert len(points(sweep)) == 9 and sweep.scenario == "scenario1_multi_wall.yaml"
    tuning = load_spec(ROOT / "diagrams" / "sweeps" / "tune_wall_field.yaml", TuneSpec)
    assert len(_initial(tuning)) == 8 and tuning.objective == "tracking_error"


@pytest.mark.parametrize("argv, field", [
    (["trials", "--runs", "0"], "--runs"),
    (["trials", "--runs", "2", "--max-duration", "1e9"], "--max-duration"),
    (["sweep", "SPEC", "--workers", "-1"], "--workers"),
    (["tune", "SPEC", "--scheduler", "somewhere"], "--scheduler"),
])
def test_bad_engine_options_are_one_line_and_exit_2(tmp_path, capsys, argv, field):
    argv = [str(_spec(tmp_path)) if a == "SPEC" else a for a in argv]
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {field}"), err
    assert not (tmp_path / "o").exists()
