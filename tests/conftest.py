"""Shared fixtures (the controller plant and its kinematics system, fri-sim processes) and the test tiers.

The markers (registered in pyproject.toml) are applied here by test module, so a
new test in a marked module is marked too.  The fast tier for contributors::

    pytest -m "not slow and not fri and not browser and not dask"
"""

import numpy as np
import pytest

#: Marks by test module: ``fri`` talks FRI over UDP on 127.0.0.1 (a scripted robot or fri-sim),
#: ``browser`` opens headless Chromium, ``dask`` starts Dask clusters, ``slow`` simulates whole
#: scenarios or many runs.
MODULE_MARKS = {
    "test_fri_closed_loop": ("fri", "slow"),
    "test_fri_sim_session": ("fri",),
    "test_fri_core_station": ("fri",),
    "test_fri_core_udp": ("fri",),
    "test_fri_faults": ("fri",),
    "test_fri_realtime": ("fri",),
    "test_fri_runs": ("fri", "slow"),
    "test_fri_sim_position": ("fri",),
    "test_fri_sim_clock": ("fri",),
    "test_fri_station": ("fri",),
    "test_replay_browser": ("browser", "slow"),
    "test_runner": ("dask", "slow"),
    "test_examples": ("slow",),
    "test_body_scenarios": ("slow",),
    "test_reproduce": ("slow",),
    "test_reference_runs": ("slow",),
    "test_metric_violations": ("slow",),
    "test_plots": ("slow",),
    "test_logs_survive": ("slow",),
    "test_scenario1": ("slow",),
    "test_scenario2": ("slow",),
    "test_scenario3": ("slow",),
    "test_scenario4": ("slow",),
    "test_trials": ("slow",),
    "test_controller_periods": ("slow",),
    "test_passivity": ("slow",),
}

#: Marks of single tests in otherwise fast modules (module name, test function name); a module
#: fixture that simulates is only skipped when every test that uses it is marked.
TEST_MARKS = {
    ("test_viz", "test_fri_dry_run_draws_the_arm_from_measured_positions"): ("fri", "slow"),
    ("test_cli", "test_short_simulation_writes_logs_metrics_and_plots"): ("slow",),
    ("test_cli", "test_diagram_command_writes_graphviz"): ("slow",),
    ("test_field_energy", "test_logged_field_energy_is_the_sum_of_its_parts"): ("slow",),
    ("test_body_contact", "test_origins_let_the_arm_through_the_edge_and_body_contact_does_not"): ("slow",),
    ("test_command_hold", "test_the_hold_is_there_only_with_the_field"): ("slow",),
    ("test_command_hold", "test_the_station_receives_the_last_ticks_command_for_a_whole_period"): ("slow",),
    ("test_command_hold", "test_a_period_of_one_plant_step_is_bitwise_the_run_without_the_field"): ("slow",),
    ("test_command_hold", "test_a_slower_controller_changes_the_run"): ("slow",),
    ("test_tool", "test_the_tool_scenario_meets_its_claims"): ("slow",),
    ("test_tool", "test_in_the_tool_scenario_the_tcp_is_the_end_effector_and_what_c1_holds"): ("slow",),
    ("test_solid_walls", "test_closed_loop_link_7_held_at_the_block_corner_and_inside_the_cell"): ("slow",),
    ("test_viz", "test_simulate_meshcat_writes_a_replay_with_the_walls_and_the_values"): ("slow",),
    ("test_wall_continuity", "test_edge_wrap_scenario_crosses_no_wall_and_keeps_the_energy_bound"): ("slow",),
    ("test_wall_continuity", "test_edge_wrap_scenario_has_no_torque_step"): ("slow",),
    ("test_sphere_wall", "test_a_trajectory_through_the_sphere_is_held_outside_it"): ("slow",),
    ("test_wall_continuity", "test_sweeping_around_every_edge_and_corner_sees_no_jump"): ("slow",),
    ("test_wall_continuity", "test_distance_history_tracks_the_side_as_the_steps_do"): ("slow",),
    ("test_solid_walls", "test_a_capsule_round_every_edge_and_corner_of_a_solid_sees_no_jump"): ("slow",),
    ("test_field_energy", "test_counting_the_fields_keeps_e_fields_within_e_max"): ("slow",),
    ("test_body_distance", "test_the_cli_summary_prints_the_body_distance_next_to_the_origin_distance"): ("slow",),
    ("test_body_distance", "test_a_logged_run_of_scenario_1_matches_a_direct_scene_graph_query"): ("slow",),
    ("test_constraints", "test_distance_matches_brute_force_nearest_point_of_dense_samples"): ("slow",),
    ("test_cli", "test_missing_file_and_bad_option"): ("slow",),
    ("test_wall_braking", "test_a_link_thrown_at_a_wall_stops_before_it_with_the_brake"): ("slow",),
    # Trials, reproduce and the examples are slow by the markers' definition (docs/dev/testing.md).
    ("test_trials_envelope", "test_people_are_drawn_inside_the_envelope_by_default_and_outside_with_beyond"): ("slow",),
    ("test_claim_verdicts", "test_reproduce_cut_short_says_not_exercised_and_strict_fails_it"): ("slow",),
    ("test_claim_verdicts", "test_a_short_healthy_run_is_passed_and_not_exercised_and_strict_refuses_it"): ("slow",),
    ("test_user_builder", "test_the_example_runs_with_its_own_station_and_with_the_shipped_one"): ("slow",),
    ("test_wall_braking", "test_a_push_far_outside_the_envelope_is_reported_so_and_the_brake_still_holds_c2"): ("slow",),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rpartition(".")[2] if item.module is not None else ""
        names = MODULE_MARKS.get(module, ()) + TEST_MARKS.get((module, item.originalname), ())
        for name in names:
            item.add_marker(getattr(pytest.mark, name))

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
