"""The bounded damping injection (terms/damping_injector.py, kernels/damping.py): the cap from M(q) and the period.

The sweeps run the whole controller diagram on the controller plant at a pose
where the spring is stretched 0.1 m (U = 10 J > E_max, so lambda < 1 and
E_total = E_max, the spring torque about 31 N m) and feed it a velocity along
the spring torque that falls through zero and reverses, or turns at low speed.
"""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from drake_energy_ctrl.control.controller import ControllerParameters, EnergyAwareController
from drake_energy_ctrl.kernels import damping as kernel
from drake_energy_ctrl.control.terms.damping_injector import DAMPING_KAPPA, DampingInjector, damping_scale
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1, random_configuration

B = 5.0 * np.eye(7)
PERIODS = (0.001, 0.002, 0.005, 0.010)
#: The sweeps' acceleration, rad/s^2: the bound's per-tick change is about kappa lambda_min(M) a = 0.7 N m here.
ACCELERATION = 1.0


def _spd(rng, n=7, low=0.1):
    A = rng.normal(size=(n, n))
    return A @ A.T + low * np.eye(n)


def test_lambda_max_never_under_estimates_and_is_tight(rng, controller_plant, kinematics):
    pairs = [(_spd(rng), _spd(rng, low=0.5)) for _ in range(100)]
    pairs += [(kinematics.compute(random_configuration(rng, controller_plant), np.zeros(7)).M, B) for _ in range(50)]
    for M, D in pairs:
        exact = float(np.max(np.linalg.eigvals(np.linalg.solve(M, D)).real))
        bound = kernel.lambda_max(M, D)
        assert exact * (1 - 1e-12) <= bound <= exact * (1 + 1e-9)


def test_lambda_max_of_a_broken_mass_matrix_is_nan():
    assert np.isnan(kernel.lambda_max(np.full((7, 7), np.nan), B))
    assert np.isnan(kernel.lambda_max(-np.eye(7), B))


def _injector(mode="bounded", period=0.001):
    return DampingInjector(B, 0.5, mode, period)


def test_bounded_beta_is_printed_below_the_cap_and_the_cap_above_it(rng, kinematics):
    inj = _injector()
    M = kinematics.compute(Q1, np.zeros(7)).M
    cap = inj.beta_max(M)
    assert cap == pytest.approx(DAMPING_KAPPA / (0.001 * np.max(np.linalg.eigvals(np.linalg.solve(M, B)).real)))
    seen_capped = seen_printed = 0
    for _ in range(400):
        v = rng.normal(size=7) * rng.choice([0.003, 0.01, 0.03, 0.3])
        tau = rng.normal(scale=5.0, size=7) + rng.uniform(0.0, 40.0) * v / np.linalg.norm(v)
        (beta, P_motion, printed, beta_max, excess), Bv = inj.full_scale(v, tau, M=M)
        assert (printed, P_motion) == pytest.approx(damping_scale(tau, v, B, 0.5))
        assert beta_max == pytest.approx(cap)
        assert 1.0 <= beta <= min(printed, max(1.0, cap)) + 1e-12
        P_net = tau @ v - beta * v @ B @ v
        if beta < printed:  # the bound applies: the power left above P_max is logged
            seen_capped += 1
            assert excess == pytest.approx(P_net - 0.5) and excess > 0
        else:
            seen_printed += 1
            assert excess == 0.0 and P_net <= 0.5 + 1e-9
    assert seen_capped > 40 and seen_printed > 40


def test_the_damping_force_rises_from_the_threshold_with_the_cap_as_its_slope(kinematics):
    """Along a direction, beta s (s = |v|_B) grows by at most cap per unit speed, where eq. 15 grows by |tau|^2 / P."""
    inj = _injector()
    M = kinematics.compute(Q1, np.zeros(7)).M
    cap = inj.beta_max(M)
    tau = np.array([0.0, 25.0, 0.0, -15.0, 0.0, 8.0, 0.0])
    u = tau / np.linalg.norm(tau) / np.sqrt(5.0)  # |u|_B = 1
    s = np.linspace(1e-4, 0.1, 4001)
    force = {}
    for mode in ("bounded", "printed"):
        f = DampingInjector(B, 0.5, mode, 0.001)
        force[mode] = np.array([f.full_scale(x * u, tau, M=M)[0][0] * x for x in s])
    slope = np.diff(force["bounded"]) / np.diff(s)
    assert slope.max() <= cap * (1 + 1e-6)
    assert (np.diff(force["printed"]) / np.diff(s)).max() > 2 * cap  # eq. 15 as printed is far steeper
    assert np.all(force["bounded"] <= force["printed"] + 1e-12)


def _stretched_controller(controller_plant, mode, period):
    c = EnergyAwareController(controller_plant, ControllerParameters(damping_injection=mode, controller_period=period))
    ctx = c.CreateDefaultContext()
    X = c.systems["kinematics"].compute(Q1, np.zeros(7)).X_WE
    c.GetInputPort("position").FixValue(ctx, Q1)
    c.GetInputPort("X_WD").FixValue(ctx, AbstractValue.Make(
        RigidTransform(X.rotation(), X.translation() + np.array([0.0, 0.0, 0.1]))))
    c.GetInputPort("velocity").FixValue(ctx, np.zeros(7))
    return c, ctx


def _sweep(c, ctx, velocity, duration, period):
    taus, energy = [], []
    for k in range(int(round(duration / period)) + 1):
        c.GetInputPort("velocity").FixValue(ctx, velocity(k * period))
        taus.append(c.GetOutputPort("torque_commanded").Eval(ctx).copy())
        energy.append(c.GetOutputPort("E_total").Eval(ctx)[0])
    return np.abs(np.diff(np.array(taus), axis=0)).max(), np.array(energy)


def _sweeps(tau_motion):
    u = tau_motion / np.linalg.norm(tau_motion)
    e2 = np.linalg.svd(u[None, :])[2][1]
    T = 0.1 / ACCELERATION
    return {  # v along the spring torque falling from 0.05 rad/s through zero to -0.05; v of 0.03 rad/s turning
        "reversed": (lambda t: 0.05 * (1 - 2 * t / T) * u, T),
        "turning": (lambda t: 0.03 * (np.cos(t / 0.03) * u + np.sin(t / 0.03) * e2), 2 * np.pi * 0.03),
    }


@pytest.mark.parametrize("period", PERIODS)
def test_velocity_through_zero_at_E_max_steps_the_command_by_at_most_1_Nm(controller_plant, period):
    c, ctx = _stretched_controller(controller_plant, "bounded", period)
    tau_motion = c.GetOutputPort("tau_motion").Eval(ctx).copy()
    assert np.linalg.norm(tau_motion) > 25.0
    for name, (velocity, duration) in _sweeps(tau_motion).items():
        step, energy = _sweep(c, ctx, velocity, duration, period)
        assert energy == pytest.approx(2.0, abs=1e-6), name  # E_total at E_max all along
        assert step <= 1.0, f"{name} at {period * 1e3:g} ms: {step:.3f} N m"


@pytest.mark.parametrize("period", PERIODS)
def test_the_printed_eq15_steps_the_same_sweep_by_more(controller_plant, period):
    """The same reversal through eq. 15 as printed: the test above can fail."""
    c, ctx = _stretched_controller(controller_plant, "printed", period)
    velocity, duration = _sweeps(c.GetOutputPort("tau_motion").Eval(ctx).copy())["reversed"]
    step, _ = _sweep(c, ctx, velocity, duration, period)
    assert step > 1.3


def test_printed_mode_is_eq15_exactly_and_reports_the_cap_it_does_not_apply(kinematics):
    inj = DampingInjector(B, 0.5, "printed", 0.005)
    ctx = inj.CreateDefaultContext()
    v = np.full(7, 0.02)
    kin = kinematics.compute(Q1, v)
    inj.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    tau = np.full(7, 20.0)
    inj.GetInputPort("tau_motion").FixValue(ctx, tau)
    beta = (tau @ v - 0.5) / (v @ B @ v)
    assert inj.GetOutputPort("beta").Eval(ctx)[0] == pytest.approx(beta)
    assert inj.GetOutputPort("beta_max").Eval(ctx)[0] == pytest.approx(inj.beta_max(kin.M)) and beta > inj.beta_max(kin.M)
    assert inj.GetOutputPort("P_excess").Eval(ctx)[0] == 0.0
    np.testing.assert_allclose(inj.GetOutputPort("torque").Eval(ctx), beta * B @ v)


def test_the_bounded_system_logs_the_cap_and_the_excess(kinematics):
    inj = _injector(period=0.005)
    ctx = inj.CreateDefaultContext()
    v = np.full(7, 0.02)
    kin = kinematics.compute(Q1, v)
    inj.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    tau = np.full(7, 20.0)
    inj.GetInputPort("tau_motion").FixValue(ctx, tau)
    beta = inj.GetOutputPort("beta").Eval(ctx)[0]
    printed = inj.GetOutputPort("beta_printed").Eval(ctx)[0]
    assert printed == pytest.approx((tau @ v - 0.5) / (v @ B @ v))
    assert 1.0 < beta < printed and beta <= inj.GetOutputPort("beta_max").Eval(ctx)[0]
    assert inj.GetOutputPort("P_excess").Eval(ctx)[0] == pytest.approx(tau @ v - beta * v @ B @ v - 0.5)
    np.testing.assert_allclose(inj.GetOutputPort("torque").Eval(ctx), beta * B @ v)


def test_a_non_finite_state_reaches_the_torque():
    inj = _injector()
    (beta, *_), Bv = inj.full_scale(np.full(7, 0.1), np.full(7, 20.0), M=np.full((7, 7), np.nan))
    assert np.isnan(beta)
    (beta, *_), _ = inj.full_scale(np.full(7, np.nan), np.full(7, 20.0), M=np.eye(7))
    assert np.isnan(beta)


@pytest.mark.parametrize("args, line", [
    (("bounded", None), "controller.damping_injection: bounded needs the controller period"),
    (("clipped", 0.001), "controller.damping_injection: must be one of bounded, printed, got 'clipped'"),
    (("bounded", 0.0), "controller period: must be > 0"),
])
def test_bad_settings_are_refused_in_one_line(args, line):
    with pytest.raises(ConfigError) as e:
        DampingInjector(B, 0.5, *args)
    assert str(e.value).startswith(line)


def test_chatter_is_an_alternation_of_large_steps():
    from drake_energy_ctrl.studies.controller_periods import chatter

    t = np.arange(200)[:, None] * np.ones((1, 7))
    smooth = 0.5 * t  # 0.5 N m per tick, one sign
    assert chatter(smooth) == (0.0, 0)
    ripple = smooth + np.where(np.arange(200) % 2 == 0, 0.0, 4.0)[:, None] * (np.arange(7) == 5)
    amplitude, ticks = chatter(ripple)
    assert amplitude == pytest.approx(3.5) and ticks == 198


def _scenario1_climb(period, mode):
    """Scenario 1 (shipped) behind a hold of ``period``, up to 2.6 s: the climb towards C2 with E_total at E_max,
    where eq. 15 as printed chatters."""
    from drake_energy_ctrl.studies.controller_periods import chatter
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import load_scenario
    from drake_energy_ctrl.studies.reproduce import scenario_file

    s = load_scenario(scenario_file("scenario1_multi_wall.yaml"))
    s.robot.controller_period = period
    s.controller.damping_injection = mode
    log, _, info = run_scenario(s, None, duration=2.6, progress=False, plots=False)
    assert np.max(log["E_total"]) == pytest.approx(2.0, rel=0.01)  # the spring at E_max during the climb
    steps = round(period / 0.001)
    return chatter(np.asarray(log["tau_held"])[::steps]), np.asarray(log["beta"]), log


@pytest.mark.parametrize("period", (0.005, 0.010))
def test_no_chatter_behind_a_slow_hold_with_the_bound(period):
    (amplitude, ticks), beta, log = _scenario1_climb(period, "bounded")
    assert amplitude == 0.0, f"{ticks} ticks alternate, by up to {amplitude:.2f} N m"
    assert np.all(beta <= np.maximum(1.0, np.asarray(log["beta_max"])) + 1e-9)


def test_eq15_as_printed_chatters_behind_a_5ms_hold():
    (amplitude, ticks), beta, _ = _scenario1_climb(0.005, "printed")
    assert amplitude > 10.0 and ticks > 10


def test_the_excess_energy_is_the_excess_power_held_over_each_sample():
    from drake_energy_ctrl.control.terms.damping_injector import power_excess_energy

    t = np.arange(0.0, 1.0005, 0.001)
    p = np.where((t >= 0.2) & (t < 0.5), 2.0, 0.0)  # 2 W for 0.3 s
    assert power_excess_energy(t, p) == pytest.approx(0.6)
    assert power_excess_energy(t[:1], p[:1]) == 0.0
