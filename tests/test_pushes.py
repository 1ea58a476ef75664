"""Scripted pushes: the ramp-hold-release profile and the forces given to the plant."""

import numpy as np
import pytest

from drake_energy_ctrl.people.pushes import ExternalPushes, push_profile
from drake_energy_ctrl.config import CartesianPush, JointPush
from drake_energy_ctrl.stations.sim_station import SimulatedIiwaStation


@pytest.mark.parametrize(
    "t, expected", [(0.0, 0.0), (1.0, 0.0), (1.25, 0.5), (1.5, 1.0), (2.4, 1.0), (2.75, 0.5), (3.0, 0.0), (9.0, 0.0)]
)
def test_profile(t, expected):
    assert push_profile(t, start=1.0, ramp=0.5, hold=1.0, release=0.5) == pytest.approx(expected)


def test_forces_on_the_plant():
    station = SimulatedIiwaStation()
    pushes = ExternalPushes(station.plant, [
        CartesianPush(name="a", link="iiwa_link_4", point=[0, 0.1, 0], force=[0, 0, -30], start=0, ramp=1, hold=1),
        JointPush(name="b", joint="iiwa_joint_2", torque=5.0, start=0, ramp=1, hold=1),
    ])
    ctx = pushes.CreateDefaultContext()
    ctx.SetTime(0.5)
    (f,) = pushes.GetOutputPort("applied_spatial_force").Eval(ctx)
    assert f.body_index == station.plant.GetBodyByName("iiwa_link_4").index()
    np.testing.assert_allclose(f.p_BoBq_B, [0, 0.1, 0])
    np.testing.assert_allclose(f.F_Bq_W.translational(), [0, 0, -15])
    np.testing.assert_allclose(pushes.GetOutputPort("applied_generalized_force").Eval(ctx), [0, 2.5, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(pushes.GetOutputPort("push_force").Eval(ctx), [0, 0, -15, 0, 0, 0])
    np.testing.assert_allclose(pushes.GetOutputPort("push_torque").Eval(ctx), [0, 2.5])
