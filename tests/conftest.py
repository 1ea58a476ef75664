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
