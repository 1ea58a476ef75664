"""The desired pose trajectory: rest to rest between waypoints, held outside."""

import numpy as np
import pytest

from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_energy_ctrl.control.desired_pose import DesiredPoseSource, DesiredPoseTrajectory, PoseWaypoint


def _traj():
    return DesiredPoseTrajectory([
        PoseWaypoint(1.0, RigidTransform([0.4, 0.0, 0.7])),
        PoseWaypoint(3.0, RigidTransform(RollPitchYaw(0, 0, 0.5), [0.6, 0.0, 0.9])),
    ])


def test_held_before_and_after():
    tr = _traj()
    np.testing.assert_allclose(tr.value(0.0).translation(), [0.4, 0.0, 0.7])
    np.testing.assert_allclose(tr.value(10.0).translation(), [0.6, 0.0, 0.9])
    assert RollPitchYaw(tr.value(10.0).rotation()).yaw_angle() == pytest.approx(0.5)


def test_rest_to_rest_with_peak_speed_one_and_a_half_times_the_mean():
    tr = _traj()
    t = np.linspace(1.0, 3.0, 2001)
    p = np.array([tr.value(ti).translation() for ti in t])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    mean = np.linalg.norm([0.2, 0, 0.2]) / 2.0
    assert speed.max() == pytest.approx(1.5 * mean, rel=1e-3)
    # the exact speed is 6 tau (1 - tau) mean: 1.5e-3 mean over the first 1 ms difference
    assert speed[0] < 2e-3 * mean and speed[-1] < 2e-3 * mean
    np.testing.assert_allclose(tr.value(2.0).translation(), [0.5, 0.0, 0.8])


def test_orientation_slerps_the_short_way():
    tr = DesiredPoseTrajectory([
        PoseWaypoint(0.0, RigidTransform(RotationMatrix.MakeZRotation(3.0), [0, 0, 0])),
        PoseWaypoint(1.0, RigidTransform(RotationMatrix.MakeZRotation(-3.0), [0, 0, 0])),
    ])
    mid = RollPitchYaw(tr.value(0.5).rotation()).yaw_angle()
    assert abs(abs(mid) - np.pi) < 1e-6


def test_times_must_increase():
    with pytest.raises(ValueError, match="increase"):
        DesiredPoseTrajectory([PoseWaypoint(1.0, RigidTransform()), PoseWaypoint(1.0, RigidTransform())])


def test_source_system_outputs_pose_and_position():
    src = DesiredPoseSource(_traj())
    ctx = src.CreateDefaultContext()
    ctx.SetTime(2.0)
    np.testing.assert_allclose(src.GetOutputPort("p_WD").Eval(ctx), [0.5, 0.0, 0.8])
    X = src.GetOutputPort("X_WD").Eval(ctx)
    np.testing.assert_allclose(X.translation(), [0.5, 0.0, 0.8])


def test_segment_with_one_orientation_keeps_it_exactly():
    R = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.0))
    tr = DesiredPoseTrajectory([PoseWaypoint(0.0, RigidTransform(R, [0, 0, 0])),
                                PoseWaypoint(1.0, RigidTransform(R, [1, 0, 0]))])
    X = tr.value(0.37)
    np.testing.assert_array_equal(X.rotation().matrix(), R.matrix())
    assert X.translation()[0] == pytest.approx(0.37**2 * (3 - 2 * 0.37))
