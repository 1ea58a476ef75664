"""Shared fixtures: the controller plant and its kinematics system."""

import numpy as np
import pytest

from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant

#: A configuration away from singularities and limits (the model's test pose).
Q1 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])


@pytest.fixture(scope="session")
def controller_plant():
    return make_controller_plant()


@pytest.fixture(scope="session")
def kinematics(controller_plant):
    return RobotKinematics(controller_plant, LINK_NAMES, "iiwa_link_7")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_configuration(rng, plant):
    lo = plant.GetPositionLowerLimits()
    hi = plant.GetPositionUpperLimits()
    return rng.uniform(0.8 * lo, 0.8 * hi)


def run_paper_scenario(path, controller: str, out=None, duration=None, plots=False):
    """Run a shipped scenario with ``controller`` ("paper" or "zone_damping", as
    ``drake-energy-ctrl reproduce`` runs it); return (log, {claim name: Claim})."""
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.studies.reproduce import with_controller
    from drake_energy_ctrl.config import load_scenario

    scenario = with_controller(load_scenario(path), controller)
    log, claims, _ = run_scenario(scenario, out, duration=duration, progress=False, plots=plots)
    return log, {c.name: c for c in claims}


def torque_steps_without_people(log):
    """Largest change of the commanded torque between two control steps (N m) while no push or hand acts."""
    tau = np.asarray(log["tau_commanded"])
    people = np.zeros(len(tau), bool)
    for key in ("push_force", "push_torque", "hand_force", "hand_torque"):
        x = np.asarray(log.get(key, np.zeros((len(tau), 0)))).reshape(len(tau), -1)
        if x.size:
            people |= np.abs(x).max(axis=1) > 0.0
    quiet = ~(people[1:] | people[:-1])
    assert quiet.sum() >= 1000, "the run has less than a second without a person to judge"
    return np.abs(np.diff(tau, axis=0)).max(axis=1)[quiet].max()


class FriSimProcesses:
    """Starts ``fri-sim`` (``python -m drake_energy_ctrl.fri_sim``) as child processes of a test.

    ``fri_sim(client_port, *args, stats=None)`` starts one talking to the
    client on 127.0.0.1:``client_port`` (``stats``: its ``--stats-json``
    file) and returns the ``Popen``; ``fri_sim.processes`` lists them in
    start order.  Whatever still runs after the test is killed.
    """

    def __init__(self):
        self.processes = []

    def __call__(self, client_port, *args, stats=None):
        import subprocess
        import sys

        command = [sys.executable, "-m", "drake_energy_ctrl.fri_sim", "--client-port", str(client_port),
                   "--log-level", "WARNING", *map(str, args)]
        if stats is not None:
            command += ["--stats-json", str(stats)]
        child = subprocess.Popen(command)
        self.processes.append(child)
        return child

    def close(self):
        for child in self.processes:
            if child.poll() is None:
                child.kill()
            child.wait(timeout=20)


@pytest.fixture
def fri_sim():
    """See :class:`FriSimProcesses`."""
    processes = FriSimProcesses()
    yield processes
    processes.close()
