"""Each claim passes on a run made to satisfy it and fails on one made to break it.

The runs are the synthetic ones of ``tests/synthetic.py`` (smooth paths, a
soft stop in front of walls and limits, a first-order lag, energy and torques
computed with Table I gains), changed the way a real failure would change them.
"""

import json
import math

import numpy as np
import pytest

from drake_energy_ctrl.analysis import metrics as m
from drake_energy_ctrl.constraints import JointLimitParameters, PlaneWall, RectangleWall
from drake_energy_ctrl.wiring.logs import RunLog

from synthetic import SYNTHETIC_WALLS, refresh_synthetic_walls, synthetic_run, with_changes

RELEASE = {"links": 12.5, "joints": 16.0}  # s, when the synthetic hands let go


@pytest.fixture(scope="module")
def _runs():
    return {name: synthetic_run(name) for name in ("corner", "links", "joints")}


def fresh(_runs, name):
    """A copy of a synthetic run's log that a test may change, with its (frozen) model."""
    log, model, release = _runs[name]
    assert release == RELEASE.get(name)
    return {k: np.array(v, copy=True) for k, v in log.items()}, model


@pytest.fixture
def corner(_runs):
    return fresh(_runs, "corner")


@pytest.fixture
def links(_runs):
    return fresh(_runs, "links")


@pytest.fixture
def joints(_runs):
    return fresh(_runs, "joints")


def link_index(log, name):
    return [str(n) for n in log["link_names"]].index(name)


# ---------------------------------------------------------------- geometry


def test_wall_normals_point_into_the_allowed_side(corner):
    log, model = corner
    np.testing.assert_allclose(model.wall("C1").shape.normal, [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(model.wall("C2").shape.normal, [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(RectangleWall.from_corners(SYNTHETIC_WALLS["C3"], "C3").normal, [0, 0, 1], atol=1e-15)


def test_signed_distance_in_front_behind_and_beyond_an_edge():
    c1 = RectangleWall.from_corners(SYNTHETIC_WALLS["C1"], "C1")
    pts = np.array([[0.45, 0.0, 0.5], [0.53, 0.0, 0.5], [0.53, 0.0, 0.94], [0.45, 0.0, 1.0]])
    d, _ = c1.distance_and_direction(pts)
    np.testing.assert_allclose(d, [0.05, -0.03, 0.05, math.hypot(0.05, 0.1)], atol=1e-12)
    plane = PlaneWall([0, 0, 0.2], [0, 0, 2.0], "P")
    np.testing.assert_allclose(plane.distance_and_direction(pts)[0], [0.3, 0.3, 0.74, 0.8])


def test_segments_crossing_a_wall_front_to_back():
    c1 = RectangleWall.from_corners(SYNTHETIC_WALLS["C1"], "C1")  # x = 0.5, y in [-1, 1], z in [0, 0.9]
    a = np.array([[0.4, 0.0, 0.5], [0.4, 0.0, 0.5], [0.4, 0.0, 1.0], [0.6, 0.0, 0.5], [0.4, 0.0, 0.5]])
    b = np.array([[0.6, 0.0, 0.5], [0.45, 0.0, 0.5], [0.6, 0.0, 1.0], [0.4, 0.0, 0.5], [0.6, 0.0, 0.95]])
    # through; stops short; passes above the top edge; back to front; meets the plane at z = 0.725
    np.testing.assert_array_equal(c1.segments_cross(a, b), [True, False, False, False, True])


def test_desired_point_beyond_the_corner_edge_is_behind_a_wall(corner):
    # (0.56, 0, 0.96) is beyond the edge of both C1 and C2, positive distance to
    # each rectangle, yet the robot would have to pass one of them to reach it.
    log, model = corner
    t = log["time"]
    state = m.desired_wall_state(log, model)
    k = np.searchsorted(t, 7.5)
    assert (state["distance"][k] > 0).all()
    assert state["behind"][k].any()
    assert not state["in_zone"][np.searchsorted(t, 0.5)].any()
    assert not state["in_zone"][-1].any()


def test_runs_of_a_mask():
    assert m.runs(np.array([0, 1, 1, 0, 1], dtype=bool)) == [(1, 3), (4, 5)]
    assert m.runs(np.zeros(4, dtype=bool)) == []
    assert m.runs(np.ones(3, dtype=bool)) == [(0, 3)]
    assert m.runs(np.array([], dtype=bool)) == []


# ---------------------------------------------------------------- walls


def test_min_wall_distance_passes_when_every_link_stays_in_front(corner):
    claim = m.min_wall_distance(*corner)
    assert claim.passed
    assert 0.015 < claim.value < 0.025  # the end effector rests ~20 mm in front
    assert "iiwa_link_7" in claim.detail


def test_min_wall_distance_fails_when_a_link_crosses_a_wall(corner):
    log, model = corner
    t = log["time"]
    l7 = link_index(log, "iiwa_link_7")
    sel = (t > 6.0) & (t < 6.3)
    log["link_positions"][sel, l7, 0] = 0.503  # 3 mm behind C1
    refresh_synthetic_walls(log, model)
    claim = m.min_wall_distance(log, model)
    assert not claim.passed
    assert claim.value == pytest.approx(-0.003)
    assert "iiwa_link_7/C1" in claim.detail and "6.0" in claim.detail
    assert claim.data["pair"] == "iiwa_link_7/C1"


def test_min_wall_distance_selects_links_and_walls(corner):
    claim = m.min_wall_distance(*corner, links=["iiwa_link_6"], walls=["C2"])
    assert claim.passed and claim.value > 0.05


def test_unknown_link_name_is_a_failed_claim_that_lists_the_names(corner):
    claim = m.min_wall_distance(*corner, links=["link7"])
    assert not claim.passed and math.isnan(claim.value)
    assert "unknown link 'link7'" in claim.detail and "iiwa_link_7" in claim.detail


def test_wall_that_acts_on_some_links_only_leaves_the_others_out(corner):
    log, model = corner
    acts_on = np.array(model.acts_on)
    acts_on[:, 0] = [n == "iiwa_link_7" for n in model.point_names]  # C1 acts on link 7 only
    model = with_changes(model, acts_on=acts_on)
    l4 = link_index(log, "iiwa_link_4")
    log["wall_distance"][:, l4, 0] = -1.0  # link 4 is not constrained by C1
    assert m.min_wall_distance(log, model).passed


def test_nan_in_the_distances_is_a_failed_claim_not_an_exception(corner):
    log, model = corner
    log["wall_distance"][1234, 2, 1] = np.nan
    claim = m.min_wall_distance(log, model)
    assert not claim.passed
    assert "NaN" in claim.detail and "wall_distance" in claim.detail and "12.34 s" in claim.detail


# ---------------------------------------------------------------- energy


@pytest.mark.parametrize("run", ["corner", "links", "joints"])
def test_energy_bound_holds_on_the_synthetic_runs(_runs, run):
    claim = m.energy_bound(*fresh(_runs, run))
    assert claim.passed and claim.value <= 1.0 + 1e-9


def test_energy_two_percent_above_e_max_fails(corner):
    log, model = corner
    k = np.searchsorted(log["time"], 7.0)
    log["E_total"][k - 5 : k + 5] = 1.02 * model.E_max
    claim = m.energy_bound(log, model)
    assert not claim.passed
    assert claim.value == pytest.approx(1.02)
    assert "7.0" in claim.detail or "6.9" in claim.detail


def test_energy_within_the_slack_passes(corner):
    log, model = corner
    log["E_total"][100] = 1.009 * model.E_max
    assert m.energy_bound(log, model).passed
    assert not m.energy_bound(log, model, slack=0.0).passed


def test_energy_with_nan_fails_with_a_clear_detail(corner):
    log, model = corner
    log["E_total"][500] = np.nan
    claim = m.energy_bound(log, model)
    assert not claim.passed and "E_total" in claim.detail and "NaN" in claim.detail


def test_missing_signal_is_a_failed_claim(corner):
    log, model = corner
    del log["E_total"]
    assert "no signal 'E_total'" in m.energy_bound(log, model).detail


# ---------------------------------------------------------------- reversals


def test_reversal_indices_count_moves_larger_than_h_only():
    t = np.linspace(0.0, 2.0, 2001)
    smooth = 0.03 - 0.02 * (1 - np.exp(-3 * t))  # an approach that settles
    assert m.reversal_indices(smooth, 1e-3) == []
    noisy = smooth + 3e-4 * np.sin(2 * np.pi * 20 * t)  # 0.3 mm of noise
    assert m.reversal_indices(noisy, 1e-3) == []
    # 2.5 periods of a 3 mm ring at 2.5 Hz on a resting distance: five extrema
    ring = np.where(t < 1.0, 0.02 + 0.003 * np.sin(2 * np.pi * 2.5 * t), 0.02)
    idx = m.reversal_indices(ring, 1e-3)
    assert len(idx) == 5
    np.testing.assert_allclose(t[idx], [0.1, 0.3, 0.5, 0.7, 0.9], atol=2e-3)
    with pytest.raises(ValueError):
        m.reversal_indices(ring, 0.0)


def test_smooth_approaches_at_a_wall_pass(links):
    claim = m.reversals(*links, walls=["C3"])
    assert claim.passed
    assert claim.value <= 2
    assert len(claim.data["approaches"]) == 3  # links 4, 6 and 7 each enter once


def add_ring(log, model, link, axis, t0, amplitude=0.003, freq=2.5, periods=2.5):
    t = log["time"]
    li = link_index(log, link)
    s = np.clip((t - t0) * freq, 0, periods)
    log["link_positions"][:, li, axis] += amplitude * np.sin(2 * np.pi * s) * ((t >= t0) & (s < periods))
    refresh_synthetic_walls(log, model)


def test_ringing_at_a_wall_fails(links):
    log, model = links
    add_ring(log, model, "iiwa_link_7", 2, t0=9.0)  # 3 mm, 2.5 Hz, five extrema
    claim = m.reversals(log, model, walls=["C3"])
    assert not claim.passed
    assert claim.value >= 5
    assert "iiwa_link_7/C3" in claim.detail


def test_ringing_while_the_desired_pose_moves_is_not_counted(corner):
    log, model = corner
    # The trajectory moves at about 0.1 m/s here: the lag changes the resting
    # distance, which is drift, not oscillation.
    add_ring(log, model, "iiwa_link_7", 0, t0=9.5)
    claim = m.reversals(log, model, links=["iiwa_link_7"])
    assert claim.passed and claim.data["ignored"] >= 5
    assert "not counted" in claim.detail
    unmasked = m.reversals(log, model, links=["iiwa_link_7"], use_desired_mask=False)
    assert not unmasked.passed and unmasked.value >= 5


def test_desired_still_mask(corner):
    log, _ = corner
    still = m.desired_still_mask(log, 1e-3)
    t = log["time"]
    assert still[t < 0.7].all() and still[t > 15.3].all()
    assert not still[(t > 2.0) & (t < 5.5)].any()
    assert still[np.searchsorted(t, 7.5)]  # the dwell in the corner


def test_joint_approaches_pass_and_a_bouncing_joint_fails(joints):
    log, model = joints
    claim = m.reversals(log, model, joints=[2, 4, 6])
    assert claim.passed and len(claim.data["approaches"]) == 3
    t = log["time"]
    burst = (t > 12.0) & (t < 13.0)
    log["q"][:, 1] -= np.where(burst, 0.03 * np.abs(np.sin(2 * np.pi * 2.0 * (t - 12.0))), 0.0)
    log["joint_limit_distance"] = np.minimum(
        log["q"] - model.joint_limits.q_lower, model.joint_limits.q_upper - log["q"]
    )
    bounced = m.reversals(log, model, joints=[2, 4, 6])
    assert not bounced.passed and bounced.value >= 4 and "joint 2" in bounced.detail


def test_joint_reversals_fall_back_to_q_and_the_limits(joints):
    log, model = joints
    del log["joint_limit_distance"]
    assert m.reversals(log, model, joints=[2, 4, 6]).passed


def test_never_entering_a_zone_is_not_an_exercised_claim(corner):
    claim = m.reversals(*corner, joints=[2, 4, 6])
    assert not claim.passed and "no approach" in claim.detail
    assert m.reversals(*corner, joints=[2, 4, 6], require_approach=False).passed


def test_reversal_spec_errors_raise(corner):
    with pytest.raises(ValueError, match="numbered 1 to 7"):
        m.reversals(*corner, joints=[0, 8])
    with pytest.raises(ValueError, match="either joints"):
        m.reversals(*corner, joints=[2], walls=["C1"])
    with pytest.raises(ValueError, match="positive"):
        m.reversals(*corner, h=-1.0)


# ---------------------------------------------------------------- tracking and return


def test_return_after_the_trajectory_leaves_the_walls(corner):
    claim = m.return_to_desired(*corner)
    assert claim.passed
    assert 0.2 < claim.value < 2.0
    assert claim.data["t_release"] == pytest.approx(13.8, abs=0.2)


def test_return_after_a_release(links):
    log, model = links
    claim = m.return_to_desired(log, model, release_time=RELEASE["links"])
    assert claim.passed and 1.0 < claim.value < 4.0


def slow_return(log, model, seconds):
    """The end effector creeps back so that it reaches 5 mm only ``seconds`` after the release."""
    t = log["time"]
    tr = RELEASE["links"]
    i = np.searchsorted(t, tr)
    e0 = log["ee_position"][i] - log["ee_desired_position"][i]
    tau = seconds / math.log(np.linalg.norm(e0) / 0.005)
    after = t >= tr
    log["ee_position"][after] = log["ee_desired_position"][after] + np.exp(-(t[after] - tr) / tau)[:, None] * e0


def test_a_return_that_takes_seven_seconds_fails(links):
    log, model = links
    slow_return(log, model, 7.0)
    claim = m.return_to_desired(log, model, release_time=RELEASE["links"])
    assert not claim.passed
    assert claim.value == pytest.approx(7.0, abs=0.05)


def test_a_return_that_never_happens_fails_with_inf(links):
    log, model = links
    slow_return(log, model, 30.0)
    claim = m.return_to_desired(log, model, release_time=RELEASE["links"])
    assert not claim.passed and math.isinf(claim.value)
    assert "never back within 5 mm" in claim.detail
    assert claim.to_dict()["value"] is None


def test_settling_just_before_the_log_ends_is_not_enough(links):
    log, model = links
    tr = RELEASE["links"]
    slow_return(log, model, log["time"][-1] - tr - 0.2)
    claim = m.return_to_desired(log, model, release_time=tr, bound=10.0)
    assert not claim.passed and "too soon" in claim.detail


def test_return_needs_something_to_return_from(links):
    log, model = links
    claim = m.return_to_desired(log, model)  # the desired pose never nears a wall
    assert not claim.passed and "no release_time" in claim.detail and claim.verdict == "not exercised"
    claim = m.return_to_desired(log, model, release_time=99.0)  # the run ended before the release
    assert not claim.passed and "after the log's end" in claim.detail and claim.verdict == "not exercised"
    claim = m.return_to_desired(log, model, release_time=-1.0)  # before the log: a bad specification
    assert "outside the log" in claim.detail and claim.verdict == "failed"


def test_tracking_with_an_offset_behind_the_walls(corner):
    claim = m.tracking_offset(*corner)
    assert claim.passed
    assert claim.data["offset_max"] > 0.05  # held back: the offset is large
    assert "C1/C2" in claim.detail


def test_tracking_that_stops_following_along_the_wall_fails_a_bound(corner):
    log, model = corner
    t = log["time"]
    behind = (t > 5.0) & (t < 9.0)
    log["ee_position"][behind, 1] -= 0.08  # stuck 8 cm off along y, which no wall restricts
    assert m.tracking_offset(log, model).passed  # reported only
    claim = m.tracking_offset(log, model, max_tangential=0.05)
    assert not claim.passed and claim.value > 0.07 and claim.bound == 0.05


def test_tracking_through_the_wall_fails(corner):
    log, model = corner
    t = log["time"]
    sel = (t > 7.0) & (t < 8.0)
    log["ee_position"][sel] = log["ee_desired_position"][sel]  # follows the trajectory through C1/C2
    claim = m.tracking_offset(log, model)
    assert not claim.passed and "NOT held back" in claim.detail
    assert claim.to_dict()["bound"] is None  # no bound given: null in metrics.json


def test_tracking_claim_not_exercised_without_a_wall_in_the_way(joints):
    claim = m.tracking_offset(*joints)
    assert not claim.passed and "never behind a wall" in claim.detail


# ---------------------------------------------------------------- sigma


def test_sigma_rises_inside_the_zone(links):
    claim = m.sigma_rises(*links, walls=["C3"])
    assert claim.passed and claim.value == 0
    assert set(claim.data) == {"iiwa_link_4/C3", "iiwa_link_6/C3", "iiwa_link_7/C3"}


def test_sigma_zero_inside_the_zone_fails(links):
    log, model = links
    l6 = link_index(log, "iiwa_link_6")
    inside = np.nonzero(log["wall_distance"][:, l6, 0] < 0.05)[0]
    log["sigma"][inside[:10], l6, 0] = 0.0
    claim = m.sigma_rises(log, model)
    assert not claim.passed and claim.value >= 10 and "iiwa_link_6/C3" in claim.detail


def test_sigma_that_falls_as_the_link_nears_the_wall_fails(links):
    log, model = links
    d = log["wall_distance"]
    log["sigma"] = np.where(d < 0.05, 0.5 * d / 0.05, 0.0)  # wrong way round
    claim = m.sigma_rises(log, model)
    assert not claim.passed and "not monotone" in claim.detail


def test_sigma_saturated_below_d_min_still_passes(links):
    log, model = links
    l7 = link_index(log, "iiwa_link_7")
    t = log["time"]
    sel = (t > 9.0) & (t < 9.5)
    log["link_positions"][sel, l7, 2] = 0.2005  # 0.5 mm from C3: the field saturates at d_min
    refresh_synthetic_walls(log, model)
    assert m.sigma_rises(log, model).passed


def test_sigma_named_link_that_never_enters_fails(corner):
    claim = m.sigma_rises(*corner, links=["iiwa_link_4"])
    assert not claim.passed and "never inside" in claim.detail
    assert m.sigma_rises(*corner).passed  # by default only the pairs that enter are judged


def test_sigma_with_nan_fails(links):
    log, model = links
    log["sigma"][10, 0, 0] = np.inf
    claim = m.sigma_rises(log, model)
    assert not claim.passed and "'sigma'" in claim.detail


# ---------------------------------------------------------------- joint limits


def test_joints_stay_inside_their_limits(joints):
    claim = m.joint_limits(*joints, joints=[2, 4, 6])
    assert claim.passed and 0.03 < claim.value < 0.1


def test_joint_past_its_controller_limit_fails(joints):
    log, model = joints
    t = log["time"]
    sel = (t > 12.0) & (t < 12.5)
    log["q"][sel, 1] = model.joint_limits.q_upper[1] + 0.01
    claim = m.joint_limits(log, model)
    assert not claim.passed and claim.value == pytest.approx(-0.01)
    assert "joint 2" in claim.detail and "PAST" in claim.detail


def test_joint_touching_the_hard_stop_fails(joints):
    log, model = joints
    limits = model.joint_limits
    model = with_changes(model, joint_limits=JointLimitParameters(  # limits are configurable
        limits.q_lower, model.hard_upper, limits.q_activation_lower, limits.q_activation_upper))
    t = log["time"]
    sel = (t > 12.0) & (t < 12.5)
    log["q"][sel, 5] = model.hard_upper[5] - 5e-4
    claim = m.joint_limits(log, model)
    assert not claim.passed and claim.value > 0
    assert "TOUCHES the hard stop" in claim.detail and "joint 6" in claim.detail


# ---------------------------------------------------------------- simultaneous activity


def test_links_inside_together(links):
    claim = m.simultaneous_activity(*links, walls=["C3"], min_duration=4.0)
    assert claim.passed and 5.5 < claim.value < 8.0
    (a, b), = claim.data["intervals"]
    assert m.simultaneous_intervals(*links, walls=["C3"]) == [(a, b)]
    assert not m.simultaneous_activity(*links, walls=["C3"], min_duration=8.0).passed


def test_joints_inside_together(joints):
    claim = m.simultaneous_activity(*joints, joints=[2, 4, 6])
    assert claim.passed and claim.value >= 7.0


def test_end_effector_in_the_corner_of_c1_and_c2(corner):
    claim = m.simultaneous_activity(*corner, links=["iiwa_link_7"], walls=["C1", "C2"], min_duration=3.0)
    assert claim.passed
    a, b = max(claim.data["intervals"], key=lambda ab: ab[1] - ab[0])
    assert a < 6.0 < 9.0 < b


def test_never_all_together_is_an_empty_interval(corner):
    claim = m.simultaneous_activity(*corner, joints=[2, 4, 6])
    assert not claim.passed and claim.value == 0.0 and claim.data["intervals"] == []
    assert "never all inside" in claim.detail


# ---------------------------------------------------------------- specs, json, summary


SPEC_CORNER = [
    {"kind": "min_wall_distance"},
    {"kind": "energy_bound", "slack": 0.01},
    {"kind": "reversals", "links": ["iiwa_link_7"], "walls": ["C1", "C2"]},
    {"kind": "return_to_desired", "params": {"tol": 0.005, "bound": 5.0}},
    {"kind": "tracking_offset", "max_tangential": 0.05},
    {"kind": "sigma_rises", "links": ["iiwa_link_7"]},
    {"kind": "joint_limits"},
    {"kind": "simultaneous_activity", "name": "corner", "links": ["iiwa_link_7"], "min_duration": 3.0},
]


def test_evaluate_claims_in_order(corner):
    claims = m.evaluate_claims(*corner, SPEC_CORNER)
    assert [c.name for c in claims] == [
        "min_wall_distance", "energy_bound", "reversals_walls", "return_time",
        "tracking_offset", "sigma_rises", "joint_limits", "corner",
    ]
    assert all(c.passed for c in claims), m.summary_lines(claims)
    assert m.all_passed(claims)


def test_metrics_json(tmp_path, corner):
    log, model = corner
    log["E_total"][50] = 1.5 * model.E_max
    claims = m.evaluate_claims(log, model, SPEC_CORNER)
    path = m.write_metrics_json(claims, tmp_path / "out" / "metrics.json")
    doc = json.loads(path.read_text())
    assert set(doc) == {"claims", "verdicts", "all_passed"} and doc["all_passed"] is False
    assert doc["verdicts"] == {"passed": len(SPEC_CORNER) - 1, "failed": 1, "not exercised": 0}
    assert len(doc["claims"]) == len(SPEC_CORNER)
    for c in doc["claims"]:
        assert set(c) == {"name", "statement", "value", "bound", "unit", "passed", "verdict", "detail"}
    energy = next(c for c in doc["claims"] if c["name"] == "energy_bound")
    assert energy["passed"] is False and energy["verdict"] == "failed" and energy["value"] == pytest.approx(1.5) and energy["bound"] == 1.01


def test_summary_lines(corner):
    log, model = corner
    log["E_total"][50] = np.nan
    lines = m.summary_lines(m.evaluate_claims(log, model, SPEC_CORNER[:3]))
    assert lines[0].startswith("PASS  min_wall_distance")
    assert lines[1].startswith("FAIL  energy_bound") and "NaN" in lines[1]
    assert lines[-1] == "1 failed, 2 passed"
    assert m.summary_lines([]) == ["no claims were checked"]
    assert not m.all_passed([])


@pytest.mark.parametrize(
    "spec, message",
    [
        ([{"kind": "wall_crossing"}], "unknown kind"),
        ([{"kind": "energy_bound", "slak": 0.01}], "unknown parameter"),
        ([{"slack": 0.01}], "unknown kind None"),
        ([{"kind": "energy_bound", "slack": 2.0}], "slack"),
        ([{"kind": "joint_limits", "joints": [2, 9]}], "numbered 1 to 7"),
        ([{"kind": "energy_bound"}, {"kind": "energy_bound"}], "unique"),
        ({"kind": "energy_bound"}, "list"),
        (["energy_bound"], "mapping"),
    ],
)
def test_specification_errors_raise_before_any_run(spec, message):
    with pytest.raises(ValueError, match=message):
        m.validate_claim_specs(spec)


def test_every_kind_on_an_empty_log_is_a_failed_claim():
    log = {k: np.zeros((0, 7)) for k in ("q", "v")}
    log["time"] = np.zeros(0)
    for kind, fn in m.CLAIM_KINDS.items():
        claim = fn(log, {})
        assert not claim.passed, kind
        assert claim.detail.startswith("not measured"), kind


def test_dataclass_spec_entries_are_accepted(corner):
    import dataclasses

    @dataclasses.dataclass
    class ClaimSpec:
        kind: str
        name: str | None = None
        params: dict = dataclasses.field(default_factory=dict)

    claims = m.evaluate_claims(*corner, [ClaimSpec("energy_bound", params={"slack": 0.02})])
    assert claims[0].bound == pytest.approx(1.02)


def test_separate_upper_activation_distance(joints):
    log, model = joints
    limits = model.joint_limits

    def upper_zone(q_activation_upper):
        return with_changes(model, joint_limits=JointLimitParameters(
            limits.q_lower, limits.q_upper, limits.q_activation_lower, q_activation_upper))

    # joints 2 and 6 are pushed to their upper limits
    assert m.simultaneous_activity(log, upper_zone(0.05), joints=[2, 4, 6]).value < 7.0
    assert m.simultaneous_activity(log, upper_zone(0.2), joints=[2, 4, 6]).value >= 7.0


def test_the_model_of_a_runlog(corner):
    log, model = corner
    claims = m.evaluate_claims(RunLog(log, model=model), None, [{"kind": "energy_bound"}])
    assert claims[0].passed



def test_each_claim_dataclass_lists_exactly_its_functions_parameters():
    import dataclasses
    import inspect

    from drake_energy_ctrl.analysis.metrics.specs import CLAIM_FUNCTIONS, CLAIM_SPECS, SPEC_OF_KIND
    from drake_energy_ctrl.config.claims import spec_name

    assert set(SPEC_OF_KIND) == set(m.CLAIM_KINDS)
    for cls in CLAIM_SPECS:
        function = CLAIM_FUNCTIONS[cls]
        assert cls.kind == function.__name__
        params = [p for p, par in inspect.signature(function).parameters.items()
                  if par.kind is inspect.Parameter.KEYWORD_ONLY]
        assert [f.name for f in dataclasses.fields(cls)] == params, cls.__name__
        assert all(f.default is None for f in dataclasses.fields(cls)), cls.__name__  # None: the function's default
        # The name the loader checks for duplicates is the one the function reports.
        for spec in (cls(), *([cls(joints=[2])] if "joints" in params else [])):
            assert spec_name(spec) == function({}, None, **{k: v for k, v in dataclasses.asdict(spec).items()
                                                            if v is not None}).name, cls.__name__


def test_typed_claim_entries_measure_what_their_mappings_do(corner):
    from drake_energy_ctrl.analysis.metrics.specs import EnergyBound, MinWallDistance, Reversals

    typed = m.evaluate_claims(*corner, [MinWallDistance(links=["iiwa_link_7"]), EnergyBound(slack=0.02),
                                        Reversals(walls=["C1"], name="rev_C1")])
    mapped = m.evaluate_claims(*corner, [{"kind": "min_wall_distance", "links": ["iiwa_link_7"]},
                                         {"kind": "energy_bound", "slack": 0.02},
                                         {"kind": "reversals", "walls": ["C1"], "name": "rev_C1"}])
    assert [c.to_dict() for c in typed] == [c.to_dict() for c in mapped]
    assert typed[1].bound == pytest.approx(1.02) and typed[2].name == "rev_C1"
