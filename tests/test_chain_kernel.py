"""The compiled chain kernel (kernels/chain.py) against the MultibodyPlant it is read from.

Every quantity of ``KinematicsData`` is compared with the plant's own queries
(``EvalBodyPoseInWorld``, ``CalcJacobianSpatialVelocity``, ``CalcMassMatrix``,
``CalcBiasTerm``, ``CalcGravityGeneralizedForces``) at random states within and
beyond the joint limits, for the iiwa with and without the tool of scenario 5,
and for random serial chains whose joints turn about arbitrary axes with welded
bodies, reflected rotor inertia and a tilted gravity, which the iiwa does not
exercise.  Plants that are not serial revolute chains are refused.
"""

import logging
from pathlib import Path

import numba
import numpy as np
import pytest

from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JacobianWrtVariable,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)

from drake_energy_ctrl.config.scenario import load_scenario
from drake_energy_ctrl.kernels import jit
from drake_energy_ctrl.kernels.chain import chain_model, chain_pass
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import FLANGE_FRAME, LINK_NAMES, add_iiwa, make_controller_plant

SCENARIO5 = Path(__file__).resolve().parents[1] / "diagrams" / "scenario5_tool.yaml"
TOL = 1e-10


def _tool():
    return load_scenario(SCENARIO5).tool


def _states(rng, plant, count):
    """Half within the joint limits, half up to twice beyond them; velocities up to a few rad/s."""
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    for k in range(count):
        q = rng.uniform(lo, hi) if k % 2 == 0 else rng.uniform(2.0 * lo, 2.0 * hi)
        yield q, rng.normal(scale=2.0, size=plant.num_velocities())


def _drake(plant, ctx, q, v, links, frame_E):
    """The plant's own answers at (q, v)."""
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, v]))
    W = plant.world_frame()
    A = np.array([plant.EvalBodyPoseInWorld(ctx, body).GetAsMatrix34() for body in links])
    tip = links[-1].body_frame()
    p_TipWo = tip.CalcPoseInWorld(ctx).inverse().translation()  # Wo in the last link's frame
    M = plant.CalcMassMatrix(ctx)
    return dict(
        p_WL=A[:, :, 3], R_WL=A[:, :, :3], A_WE=frame_E.CalcPoseInWorld(ctx).GetAsMatrix34(),
        J_WE=plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame_E, np.zeros(3), W, W),
        M=M, Cv=plant.CalcBiasTerm(ctx), tau_g=plant.CalcGravityGeneralizedForces(ctx), T=0.5 * v @ M @ v,
        joint_axes=plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, tip, p_TipWo, W, W),
    )


def _assert_equal(got: dict, ref: dict, where: str):
    for name, value in ref.items():
        np.testing.assert_allclose(got[name], value, rtol=0, atol=TOL, err_msg=f"{name} at {where}")


@pytest.mark.parametrize("with_tool, ee_frame", [
    (False, "iiwa_link_7"), (False, FLANGE_FRAME), (True, "tool_tcp"), (True, FLANGE_FRAME),
])
def test_every_field_equals_the_plant(rng, with_tool, ee_frame):
    plant = make_controller_plant(_tool() if with_tool else None)
    kin_sys = RobotKinematics(plant, LINK_NAMES, ee_frame)
    assert kin_sys.uses_kernel
    ctx = plant.CreateDefaultContext()
    links = [plant.GetBodyByName(name) for name in LINK_NAMES]
    frame_E = plant.GetFrameByName(ee_frame)
    for q, v in _states(rng, plant, 60):
        kin = kin_sys.compute(q, v)
        ref = _drake(plant, ctx, q, v, links, frame_E)
        got = {name: getattr(kin, name) for name in ref}
        got["X_WE"] = kin.X_WE.GetAsMatrix34()
        ref["X_WE"] = ref["A_WE"]
        _assert_equal(got, ref, f"q={q}, v={v}")
        np.testing.assert_array_equal(kin.q, q)
        np.testing.assert_array_equal(kin.v, v)


def test_the_tool_changes_the_dynamics_it_is_checked_on(rng):
    """The tool's 1 kg is in M, Cv and tau_g (so the comparison above covers the folded inertia)."""
    bare = RobotKinematics(make_controller_plant(), LINK_NAMES, "iiwa_link_7")
    tooled = RobotKinematics(make_controller_plant(_tool()), LINK_NAMES, "iiwa_link_7")
    q, v = rng.uniform(-1.0, 1.0, 7), rng.normal(size=7)
    a, b = bare.compute(q, v), tooled.compute(q, v)
    assert np.abs(a.M - b.M).max() > 1e-2
    assert np.abs(a.tau_g - b.tau_g).max() > 1.0
    assert np.abs(a.Cv - b.Cv).max() > 1e-3


def _random_inertia(rng):
    M = SpatialInertia.SolidBoxWithMass(rng.uniform(0.2, 3.0), *rng.uniform(0.02, 0.3, size=3))
    M = M.ReExpress(RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, size=3))))
    return M.Shift(rng.normal(scale=0.1, size=3))  # about a point away from the centre of mass


def _random_pose(rng, scale=0.2):
    return RigidTransform(RollPitchYaw(rng.uniform(-np.pi, np.pi, size=3)), rng.normal(scale=scale, size=3))


def _random_chain(rng, n=5, hang=None, prismatic=None, free_body=False, no_gravity=False):
    """A serial chain with arbitrary axes, joint frame offsets on both sides, welded bodies and rotors.

    ``hang = (i, k)`` hangs link i from link k instead of link i-1; ``prismatic = i``
    makes joint i prismatic; ``free_body`` adds an unjointed body; ``no_gravity``
    disables gravity for the chain's model instance.
    """
    plant = MultibodyPlant(0.0)
    instance = plant.AddModelInstance("chain")
    base = plant.AddRigidBody("base", instance, _random_inertia(rng))
    plant.WeldFrames(plant.world_frame(), base.body_frame(), _random_pose(rng))
    links = []
    for i in range(n):
        link = plant.AddRigidBody(f"link_{i}", instance, _random_inertia(rng))
        parent = base if i == 0 else links[i - 1 if hang is None or hang[0] != i else hang[1]]
        F = plant.AddFrame(FixedOffsetFrame(f"F_{i}", parent.body_frame(), _random_pose(rng)))
        M = plant.AddFrame(FixedOffsetFrame(f"M_{i}", link.body_frame(), _random_pose(rng)))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        if prismatic == i:
            joint = plant.AddJoint(PrismaticJoint(f"joint_{i}", F, M, axis))
        else:
            joint = plant.AddJoint(RevoluteJoint(f"joint_{i}", F, M, axis))
        actuator = plant.AddJointActuator(f"motor_{i}", joint)
        actuator.set_default_rotor_inertia(rng.uniform(1e-5, 1e-4))
        actuator.set_default_gear_ratio(rng.uniform(50.0, 200.0))
        if i % 2 == 1:  # a body welded to the link, and one welded to that one
            a = plant.AddRigidBody(f"payload_{i}", instance, _random_inertia(rng))
            plant.WeldFrames(link.body_frame(), a.body_frame(), _random_pose(rng))
            b = plant.AddRigidBody(f"payload_{i}_b", instance, _random_inertia(rng))
            plant.WeldFrames(a.body_frame(), b.body_frame(), _random_pose(rng))
        links.append(link)
    tip_payload = plant.AddRigidBody("tip_payload", instance, _random_inertia(rng))
    plant.WeldFrames(links[-1].body_frame(), tip_payload.body_frame(), _random_pose(rng))
    plant.AddFrame(FixedOffsetFrame("E", tip_payload.body_frame(), _random_pose(rng)))
    if free_body:
        plant.AddRigidBody("loose", instance, _random_inertia(rng))
    plant.mutable_gravity_field().set_gravity_vector([1.5, -2.0, -9.5])
    if no_gravity:
        plant.set_gravity_enabled(instance, False)
    plant.Finalize()
    return plant, [f"link_{i}" for i in range(n)]


def _kernel(model, q, v):
    n = q.shape[0]
    e = np.empty
    out = dict(q=e(n), v=e(n), p_WL=e((n, 3)), R_WL=e((n, 3, 3)), A_WE=e((3, 4)), J_WE=e((6, n)), M=e((n, n)),
               Cv=e(n), tau_g=e(n), joint_axes=e((6, n)))
    out["T"] = chain_pass(q, v, model.joints, model.extra, *out.values())
    return out


@pytest.mark.parametrize("seed", range(4))
def test_random_serial_chains_equal_the_plant(seed):
    rng = np.random.default_rng(700 + seed)
    plant, names = _random_chain(rng)
    model = chain_model(plant, names, "E")
    assert np.all(model.joints[:, 40] > 0.01)  # the rotors' reflected inertia was read (M checks its value)
    ctx = plant.CreateDefaultContext()
    links = [plant.GetBodyByName(name) for name in names]
    frame_E = plant.GetFrameByName("E")
    for _ in range(50):
        q, v = rng.uniform(-2 * np.pi, 2 * np.pi, size=len(names)), rng.normal(scale=2.0, size=len(names))
        got = _kernel(model, q, v)
        _assert_equal(got, _drake(plant, ctx, q, v, links, frame_E), f"q={q}, v={v}")


def test_end_effector_on_a_middle_link_has_zero_columns_beyond_it(rng):
    plant, names = _random_chain(rng)
    plant_ctx = plant.CreateDefaultContext()
    model = chain_model(plant, names, "F_3")  # joint 3's parent frame, fixed to link 2
    assert model.ee_link == 2
    q, v = rng.normal(size=5), rng.normal(size=5)
    got = _kernel(model, q, v)
    frame = plant.GetFrameByName("F_3")
    ref = _drake(plant, plant_ctx, q, v, [plant.GetBodyByName(n) for n in names], frame)
    _assert_equal(got, ref, "F_3")
    assert np.all(got["J_WE"][:, 3:] == 0.0) and np.abs(got["J_WE"][:, :3]).max() > 0.1


@pytest.mark.parametrize("kwargs, message", [
    (dict(hang=(3, 1)), "hangs link 3 from 'link_1'"),
    (dict(prismatic=2), "joint 'joint_2' is a prismatic joint"),
    (dict(free_body=True), "the plant has 12 positions and 11 velocities"),
    (dict(no_gravity=True), "gravity is disabled"),
])
def test_a_plant_that_is_not_a_serial_revolute_chain_is_refused(rng, kwargs, message):
    plant, names = _random_chain(rng, **kwargs)
    with pytest.raises(ValueError, match=f"not a serial chain of revolute joints: .*{message}"):
        chain_model(plant, names, "E")


def test_an_end_effector_off_the_chain_is_refused(rng):
    plant, names = _random_chain(rng)
    with pytest.raises(ValueError, match="'F_0' is not fixed to a link of the chain"):
        chain_model(plant, names, "F_0")  # on the base, welded to the world


def test_robot_kinematics_falls_back_to_drake_for_a_refused_plant(rng):
    plant = MultibodyPlant(0.0)
    instance = add_iiwa(plant)
    plant.set_gravity_enabled(instance, False)
    plant.Finalize()
    kin_sys = RobotKinematics(plant, LINK_NAMES, FLANGE_FRAME)
    assert not kin_sys.uses_kernel
    ctx = plant.CreateDefaultContext()
    links = [plant.GetBodyByName(name) for name in LINK_NAMES]
    for q, v in _states(rng, plant, 4):
        kin = kin_sys.compute(q, v)
        ref = _drake(plant, ctx, q, v, links, plant.GetFrameByName(FLANGE_FRAME))
        _assert_equal({name: getattr(kin, name) for name in ref}, ref, "fallback")
        assert np.all(kin.tau_g == 0.0)


def test_each_result_is_new_and_owns_its_arrays(kinematics, rng):
    """A stored KinematicsData keeps its values: nothing is shared with the next call or the caller."""
    q, v = rng.normal(size=7), rng.normal(size=7)
    first = kinematics.compute(q, v)
    saved = {name: np.array(getattr(first, name)) for name in ("q", "v", "p_WL", "R_WL", "A_WE", "J_WE", "M", "Cv",
                                                                "tau_g", "joint_axes")}
    q[:] += 0.3
    v[:] -= 0.2
    second = kinematics.compute(q, v)
    for name, value in saved.items():
        np.testing.assert_array_equal(getattr(first, name), value, err_msg=name)
        assert not np.shares_memory(getattr(first, name), getattr(second, name)), name
    assert np.abs(second.M - first.M).max() > 1e-3


def test_a_non_finite_state_gives_nan_everywhere(kinematics):
    q = np.zeros(7)
    q[4] = np.nan
    kin = kinematics.compute(q, np.zeros(7))
    for name in ("p_WL", "R_WL", "J_WE", "M", "Cv", "tau_g", "joint_axes"):
        assert np.all(np.isnan(getattr(kin, name))), name
    assert np.isnan(kin.T)
    kin = kinematics.compute(np.zeros(7), np.full(7, np.inf))
    assert np.all(np.isnan(kin.M))


def test_a_state_of_the_wrong_size_is_refused(kinematics):
    with pytest.raises(ValueError, match=r"q and v must have shape \(7,\)"):
        kinematics.compute(np.zeros(6), np.zeros(7))
    with pytest.raises(ValueError, match=r"q and v must have shape \(7,\)"):
        kinematics.compute(np.zeros(7), np.zeros((7, 1)))


def test_lists_and_integer_states_are_accepted(kinematics):
    a = kinematics.compute([0, 1, 0, -1, 0, 1, 0], [0] * 7)
    b = kinematics.compute(np.array([0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0]), np.zeros(7))
    np.testing.assert_array_equal(a.M, b.M)


def _twice(x):
    return 2.0 * x


def test_kernels_are_cached_on_disk_when_a_folder_is_writable():
    from numba.core.caching import FunctionCache

    assert isinstance(jit.njit(_twice)._cache, FunctionCache)


def test_kernels_compile_in_memory_when_no_cache_folder_is_writable(monkeypatch, caplog):
    """numba finds no cache folder (only the zip-file locator, which fits no source file): no error, one warning."""
    from numba.core.caching import NullCache

    monkeypatch.setattr(numba.core.config, "CACHE_LOCATOR_CLASSES", "ZipCacheLocator")
    monkeypatch.setattr(jit, "_warned", False)
    with caplog.at_level(logging.WARNING, logger="drake_energy_ctrl.kernels.jit"):
        twice = jit.njit(_twice)
    assert isinstance(twice._cache, NullCache)
    assert twice(1.5) == 3.0
    assert "numba cannot write a kernel cache" in caplog.text
