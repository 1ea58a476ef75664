"""Passivity check: without damping, friction or fields, the closed loop conserves T + U but for two known terms.

The simulated iiwa (frictionless, gravity compensated by the station) under the
paper's controller with lambda = 1 (E_max = 20 J, the largest a scenario may set,
above the swing's 12.6 J), the damping off (B = 1e-9 I, P_max so high that beta stays 1), no walls and no joint-limit
field, holding a desired pose 0.11 m from the start: the spring swings the arm
(up to 2 rad/s) for 4 s. The controller commands ``tau = -dU/dq + C(q, v) v``
and the plant obeys ``M dv/dt + C(q, v) v = tau``, so ``M dv/dt = -dU/dq`` and

    d(T + U)/dt = (1/2) v^T dM/dt v = v^T C(q, v) v = v . tau_coriolis

(``dM/dt - 2 C`` is skew-symmetric): the Coriolis compensation does work on the
robot. Everything else ``E - E(0) - W_coriolis`` (``W_coriolis`` the integral of
``v . tau_coriolis``) is the discretisation of the discrete plant and the
sampled controller, of first order in the step. The test checks that

- T + U stays within 1.5 % of its start value at 1 ms (measured 1.3 %);
- the residual halves when the step halves (measured ratio 0.498);
- the Richardson extrapolation to zero step of the drift equals that of
  ``W_coriolis`` to 2 % of its peak (measured 0.9 %): the Coriolis compensation
  explains all of the drift that does not vanish with the step.
"""

import numpy as np
import pytest

from drake_energy_ctrl.config.scenario import loads_scenario
from drake_energy_ctrl.studies.run import run_scenario

DURATION = 4.0
B_OFF = 1e-9  # N m s/rad: B must be positive definite; this much damps nothing measurable


def _scenario(time_step: float):
    B = (B_OFF * np.eye(7)).tolist()
    return loads_scenario(f"""
name: passivity
duration: {DURATION}
robot: !Sim {{time_step: {time_step}, friction: !NoFriction {{}}}}
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
controller: {{E_max: 20.0, P_max: 1.0e9, B: {B}}}
walls: []
joint_limits: {{enabled: false}}
trajectory:
  waypoints: [{{time: 0.0, position: [0.416, 0.1, 0.768]}}]
claims: []
""")


def _balance(time_step: float) -> dict:
    """E - E(0), the Coriolis compensation's work, the damping's, sampled every 1 ms."""
    log, _, info = run_scenario(_scenario(time_step), None, progress=False, plots=False)
    assert info["friction"] == "none"
    v = np.asarray(log["v"])
    E = np.asarray(log["T"]) + np.asarray(log["U"])
    def work(tau):  # left Riemann sum: the torque held over each step, as the plant applies it
        return np.concatenate([[0.0], np.cumsum(np.sum(v * np.asarray(tau), axis=1)[:-1] * time_step)])
    every = int(round(1e-3 / time_step))
    return {
        "E0": float(E[0]),
        "drift": (E - E[0])[::every],
        "W_coriolis": work(log["tau_coriolis"])[::every],
        "W_damping": work(log["tau_damping"])[::every],
        "lambda": np.asarray(log["lambda"]),
        "beta": np.asarray(log["beta"]),
        "v_max": float(np.abs(v).max()),
    }


@pytest.fixture(scope="module")
def runs():
    return {h: _balance(h) for h in (1e-3, 5e-4)}


def test_the_run_is_undamped_unscaled_and_swings(runs):
    for run in runs.values():
        assert np.all(run["lambda"] == 1.0) and np.all(run["beta"] == 1.0)
        assert np.abs(run["W_damping"]).max() < 1e-6  # J: the damping is off
        assert run["v_max"] > 1.0  # rad/s: a real swing, not a robot at rest
        assert 12.0 < run["E0"] < 13.0


def test_energy_is_conserved_to_one_and_a_half_percent_at_1_ms(runs):
    run = runs[1e-3]
    assert np.abs(run["drift"]).max() <= 0.015 * run["E0"]


def test_the_residual_after_the_coriolis_work_is_first_order_in_the_step(runs):
    coarse = np.abs(runs[1e-3]["drift"] - runs[1e-3]["W_coriolis"]).max()
    fine = np.abs(runs[5e-4]["drift"] - runs[5e-4]["W_coriolis"]).max()
    assert 0.45 < fine / coarse < 0.55


def test_the_coriolis_compensation_explains_the_drift_that_does_not_vanish_with_the_step(runs):
    coarse, fine = runs[1e-3], runs[5e-4]
    drift_0 = 2.0 * fine["drift"] - coarse["drift"]  # Richardson extrapolation to step 0
    coriolis_0 = 2.0 * fine["W_coriolis"] - coarse["W_coriolis"]
    peak = np.abs(coriolis_0).max()
    assert peak > 0.05  # J: the Coriolis compensation does work worth measuring
    assert np.abs(drift_0 - coriolis_0).max() < 0.02 * peak
    # Without counting it, the extrapolated drift is far from zero: the compensation is not passive.
    assert np.abs(drift_0).max() > 0.5 * peak
