"""Shared fixtures: the controller plant and its kinematics system."""

import numpy as np
import pytest

from drake_energy_ctrl.kinematics import RobotKinematics
from drake_energy_ctrl.model import LINK_NAMES, make_controller_plant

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
    from drake_energy_ctrl.cli import run_scenario
    from drake_energy_ctrl.reproduce import with_controller
    from drake_energy_ctrl.scenario import load_scenario

    scenario = with_controller(load_scenario(path), controller)
    log, claims, _ = run_scenario(scenario, out, duration=duration, progress=False, plots=plots)
    return log, {c.name: c for c in claims}
