"""Cost of the compiled kernels (drake_energy_ctrl/kernels/): per call and to compile.

Per call, in thread CPU time, interleaved repetitions in one process, medians
with [min-max]: ``RobotKinematics.compute`` with the chain kernel and with
Drake's queries (``kernel=False``), and ``MotionSpring.evaluate`` at scenario
1's start pose.  Compile cost: a fresh process with an empty numba cache
(``NUMBA_CACHE_DIR`` in a temporary folder) builds the controller plant and
runs one kinematics pass and one spring evaluation; then a second process
with that cache does the same.

    .venv/bin/python scripts/bench_kernels.py [--calls 2000] [--repetitions 9]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

_FIRST_TICK = """
import time
t0 = time.perf_counter()
import numpy as np
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant
from drake_energy_ctrl.control.terms.motion_spring import MotionSpring
t1 = time.perf_counter()
kin = RobotKinematics(make_controller_plant(), LINK_NAMES, "iiwa_link_7").compute(np.zeros(7), np.zeros(7))
t2 = time.perf_counter()
MotionSpring(np.eye(3), np.eye(3), np.zeros((3, 3))).evaluate(kin, kin.X_WE)
t3 = time.perf_counter()
print(f"{t1 - t0:.2f} {t2 - t1:.2f} {t3 - t2:.2f}")
"""


def _per_call(calls: int, repetitions: int) -> None:
    from pydrake.math import RigidTransform

    from drake_energy_ctrl.config.scenario import load_scenario
    from drake_energy_ctrl.robot.kinematics import RobotKinematics
    from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant
    from drake_energy_ctrl.control.terms.motion_spring import MotionSpring

    scenario = load_scenario(ROOT / "diagrams" / "scenario1_multi_wall.yaml")
    plant = make_controller_plant()
    ee = scenario.controller.end_effector_frame
    kernel, drake = RobotKinematics(plant, LINK_NAMES, ee), RobotKinematics(plant, LINK_NAMES, ee, kernel=False)
    q, v = np.asarray(scenario.q0, dtype=float), np.full(7, 0.05)
    c = scenario.controller
    spring = MotionSpring(np.asarray(c.Kt, float), np.asarray(c.Kr, float), np.asarray(c.Kc, float))
    kin = kernel.compute(q, v)
    X_WD = kin.X_WE @ RigidTransform([0.01, 0.02, -0.01])
    cases = {
        "kinematics pass, chain kernel": lambda: kernel.compute(q, v),
        "kinematics pass, Drake's queries": lambda: drake.compute(q, v),
        "motion spring evaluate (kernel)": lambda: spring.evaluate(kin, X_WD),
    }
    times = {name: [] for name in cases}
    for _ in range(repetitions):
        for name, call in cases.items():
            call()
            start = time.thread_time_ns()
            for _ in range(calls):
                call()
            times[name].append((time.thread_time_ns() - start) / calls / 1e3)
    print("| piece | us per call (thread CPU) |\n|---|---|")
    for name, t in times.items():
        t = sorted(t)
        print(f"| {name} | {t[len(t) // 2]:.1f} [{t[0]:.1f}-{t[-1]:.1f}] |")


def _compile_cost() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        print("\n| numba cache | imports s | plant + first kinematics pass s | first spring evaluation s |\n|---|---|---|---|")
        for label in ("empty (first run)", "filled (every later run)"):
            out = subprocess.run([sys.executable, "-c", _FIRST_TICK], env=env, capture_output=True, text=True,
                                 check=True).stdout.split()
            print(f"| {label} | {out[0]} | {out[1]} | {out[2]} |")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls per repetition")
    parser.add_argument("--repetitions", type=int, default=9, help="interleaved repetitions")
    args = parser.parse_args(argv)
    _per_call(args.calls, args.repetitions)
    _compile_cost()


if __name__ == "__main__":
    main()
