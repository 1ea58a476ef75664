"""FRI runs that fail say so: exit status 1, a failed ``fri_session`` claim, a run status that says why.

Scenario 1 over FRI (``diagrams/scenario1_multi_wall_fri.yaml``, cut to 1 s)
against a real ``fri-sim`` child process on 127.0.0.1, in lockstep (each
robot tick waits for the client's reply: a loaded machine slows the run, it
does not change it).  Three failures: the robot ends the session early (an
abort as the client sees it), the session never reaches COMMANDING_ACTIVE,
and a lossy link; and a clean run that passes.  The log keeps the FRI
signals and one row per received message, the lost ones visible as gaps.
"""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.config import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FRI_SCENARIO = ROOT / "diagrams" / "scenario1_multi_wall_fri.yaml"
DURATION = 1.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def fri_scenario(tmp_path, port, startup_timeout=30.0) -> Path:
    """The shipped FRI scenario, 1 s long, on ``port``, with lockstep-friendly client timeouts (an overlay on it)."""
    path = tmp_path / "fri.yaml"
    path.write_text(f"base: {FRI_SCENARIO}\nduration: {DURATION}\n"
                    f"robot: !Fri {{port: {port}, startup_timeout: {startup_timeout}, receive_timeout: 5.0, "
                    "late_factor: 10.0, await_command: 10.0}\n")
    return path


#: fri-sim as these tests run it: the scenario's robot settings, in lockstep, a short start.
RUN_ARGS = ("--scenario", str(FRI_SCENARIO), "--lockstep", "--quality-window", "40", "--command-delay", "0.02")


def _claim(claims, name):
    return next(c for c in claims if c.name == name)


def test_a_clean_run_completes_and_its_fri_session_claim_holds(tmp_path, fri_sim):
    port = free_port()
    fri_sim(port, *RUN_ARGS, "--active-duration", "30")
    log, claims, info = run_scenario(load_scenario(fri_scenario(tmp_path, port)), tmp_path / "out",
                                     progress=False, plots=False)
    fri_sim.processes[0].terminate()
    assert info["status"] == "completed" and info["failure"] is None, info
    session = _claim(claims, "fri_session")
    assert session.passed and session.value == 0.0, session
    # The log keeps the FRI signals, per tick and per received message.
    n = len(log["time"])
    assert n == round(DURATION / 0.001) + 1
    assert np.all(log["session_state"] == 4) and log["torque_sent"].shape == (n, 7)
    assert log["torque_gate"][-1] == 1.0 and log["fri_status"].shape == (n, 16)
    assert list(log["fri_status_names"][:3]) == ["received", "used", "sent"]
    status = dict(zip(log["fri_status_names"], log["fri_status"][-1]))
    # (The record goes on past the last tick: the fade-out's messages.)
    received = int(status["received"])
    assert len(log["fri_rx_sequence_counter"]) > received
    assert np.all(np.diff(log["fri_rx_sequence_counter"][:received]) == 1)
    assert np.sum(log["fri_rx_gap"]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["run"]["status"] == "completed" and metrics["run"]["fri_status"]["lost"] == 0


def test_the_robot_ending_the_session_fails_the_run_with_exit_1(tmp_path, fri_sim):
    """fri-sim closes the session 0.3 s into commanding: the run stops there and exits 1, not 0."""
    port = free_port()
    fri_sim(port, *RUN_ARGS, "--active-duration", "0.3")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", "simulate", str(fri_scenario(tmp_path, port)),
                        "--out", str(out), "--quiet", "--no-plots"], capture_output=True, text=True, timeout=300,
                       env=env)
    assert r.returncode == 1, r.stderr
    # a normal end on the robot's side, not an abort
    assert "error: the run failed: the robot ended the motion" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "FAIL  fri_session" in r.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["run"]["status"] == "failed" and not metrics["all_passed"]
    session = next(c for c in metrics["claims"] if c["name"] == "fri_session")
    assert not session["passed"] and "left COMMANDING_ACTIVE for IDLE" in session["detail"]
    assert metrics["run"]["simulated_time_s"] < DURATION  # stopped when the robot stopped
    from drake_energy_ctrl.wiring.logs import load_log

    log = load_log(out / "log.npz")
    assert log["session_state"][0] == 4 and log["session_state"][-1] == 0  # ACTIVE, then IDLE


def test_a_session_that_never_commands_fails_at_once(tmp_path):
    """No robot at all: after startup_timeout the run stops, exit status 'failed', nothing commanded."""
    log, claims, info = run_scenario(load_scenario(fri_scenario(tmp_path, free_port(), startup_timeout=0.3)),
                                     tmp_path / "out", progress=False, plots=False)
    assert info["status"] == "failed"
    assert info["failure"].startswith("the FRI session never reached COMMANDING_ACTIVE")
    session = _claim(claims, "fri_session")
    assert not session.passed and "never reached COMMANDING_ACTIVE" in session.detail
    assert len(log["time"]) <= 101  # at most one chunk of 0.1 s before it stopped


def test_a_lossy_link_fails_the_run_and_the_log_shows_every_gap(tmp_path, fri_sim):
    """5 % of the monitoring messages lost (above max_lost_share, 1 %): the run completes but fails."""
    port = free_port()
    stats = tmp_path / "stats.json"
    fri_sim(port, *RUN_ARGS, "--active-duration", "30", "--seed", "3", "--faults-from", "0.3",
                                   "--loss-rate", "0.05", stats=stats)
    log, claims, info = run_scenario(load_scenario(fri_scenario(tmp_path, port)), tmp_path / "out",
                                     progress=False, plots=False)
    fri_sim.processes[0].terminate()
    assert fri_sim.processes[0].wait(timeout=20) == 0
    injected = json.loads(stats.read_text())["faults"]["lost"]
    assert info["status"] == "failed" and "of the robot's cycles were lost" in info["failure"], info
    session = _claim(claims, "fri_session")
    assert not session.passed and 0.02 < session.value < 0.1
    status = dict(zip(log["fri_status_names"], log["fri_status"][-1]))
    assert status["lost"] > 20
    # One row per received message; the sequence counter gaps are the lost ones.
    received = int(status["received"])
    assert len(log["fri_rx_sequence_counter"]) >= received
    assert np.sum(log["fri_rx_gap"][:received]) == status["lost"]
    assert status["lost"] <= injected  # the injector went on losing after the run (the fade-out, the end)


_NOTHING_COMPILES_IN_THE_RUN = r"""
import sys
from numba.core.registry import CPUDispatcher
from pydrake.systems.analysis import Simulator
from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.studies.run import _warm_up
from drake_energy_ctrl.wiring.builder import build_diagram

def signatures():
    return {f"{m.__name__}.{k}": len(v.signatures) for m in list(sys.modules.values())
            if getattr(m, "__name__", "").startswith("drake_energy_ctrl")
            for k, v in list(vars(m).items()) if isinstance(v, CPUDispatcher)}

built = build_diagram(load_scenario(sys.argv[1]))
simulator = Simulator(built.diagram)
_warm_up(built, simulator.get_context())
before = signatures()
simulator.Initialize()
simulator.AdvanceTo(0.05)
after = signatures()
print(sum(before.values()), sorted(k for k in after if after[k] != before.get(k, 0)))
"""


def test_the_warm_up_compiles_every_kernel_a_tick_calls():
    """The warm-up before the session (run_scenario's) leaves no kernel to compile in a robot cycle.

    In a fresh interpreter (no kernel compiled yet in it): after the warm-up, 50 ticks of scenario 1
    add no signature to any compiled kernel. The loggers' field potentials (the energy accounting)
    were compiled in the run's first ticks before, seconds each when numba's cache was cold, and the
    robot, already commanding, waited.
    """
    r = subprocess.run([sys.executable, "-c", _NOTHING_COMPILES_IN_THE_RUN,
                        str(ROOT / "diagrams" / "scenario1_multi_wall.yaml")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    compiled, late = r.stdout.strip().splitlines()[-1].split(" ", 1)
    assert int(compiled) > 10 and late == "[]", r.stdout
