"""Every figure is written from a synthetic run; a log missing a signal skips only its figure."""

import logging

import matplotlib.image
import numpy as np
import pytest

from drake_energy_ctrl.analysis import plots
from drake_energy_ctrl.wiring.logs import RunLog

from synthetic import synthetic_run, with_changes


@pytest.fixture(scope="module")
def _runs():
    return {name: synthetic_run(name)[:2] for name in ("corner", "links", "joints")}


def fresh(_runs, name):
    log, model = _runs[name]
    return {k: np.array(v, copy=True) for k, v in log.items()}, model


def assert_png(path, min_width=800):
    assert path.exists() and path.stat().st_size > 20_000, path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(path)
    assert image.shape[1] >= min_width
    assert image[..., :3].std() > 0.05  # not a blank canvas


@pytest.mark.parametrize("run", ["corner", "links", "joints"])
def test_every_figure_is_written(tmp_path, _runs, run):
    log, model = fresh(_runs, run)
    skipped = []
    paths = plots.make_plots(log, model, tmp_path / run, skipped=skipped)
    assert skipped == []
    assert [p.name for p in paths] == [plots.FIGURE_FILES[f] for f in plots.FIGURES]
    for p in paths:
        assert_png(p)


def test_a_subset_of_figures(tmp_path, _runs):
    paths = plots.make_plots(*fresh(_runs, "links"), tmp_path, figures=["fig6", "fig4"])
    assert [p.name for p in paths] == ["fig6_link_walls.png", "fig4_energy.png"]
    assert sorted(f.name for f in tmp_path.iterdir()) == ["fig4_energy.png", "fig6_link_walls.png"]


def test_unknown_figure_name_raises(tmp_path, _runs):
    with pytest.raises(ValueError, match="unknown figure"):
        plots.make_plots(*fresh(_runs, "links"), tmp_path, figures=["fig5"])


def test_missing_signal_skips_that_figure_with_a_message(tmp_path, _runs, caplog):
    log, model = fresh(_runs, "joints")
    del log["tau_jla"]
    skipped = []
    with caplog.at_level(logging.WARNING, logger="drake_energy_ctrl.analysis.plots"):
        paths = plots.make_plots(log, model, tmp_path, skipped=skipped)
    assert "fig7_joint_limits.png" not in [p.name for p in paths]
    assert len(paths) == len(plots.FIGURES) - 1
    assert skipped == [("fig7", "fig7 needs 'tau_jla', which the log does not have")]
    assert "skipping fig7" in caplog.text and "tau_jla" in caplog.text


def test_missing_link_positions_skip_fig6_only(tmp_path, _runs):
    log, model = fresh(_runs, "links")
    del log["link_positions"]
    skipped = []
    paths = plots.make_plots(log, model, tmp_path, skipped=skipped)
    assert [name for name, _ in skipped] == ["fig6"] and "link_positions" in skipped[0][1]
    assert len(paths) == len(plots.FIGURES) - 1


def test_optional_hand_force_only_changes_the_overview(tmp_path, _runs):
    log, model = fresh(_runs, "links")
    del log["hand_force"], log["hand_names"]
    skipped = []
    paths = plots.make_plots(log, model, tmp_path, figures=["overview"], skipped=skipped)
    assert skipped == [] and len(paths) == 1
    assert_png(paths[0])


def test_push_force_of_the_run_log_is_drawn_as_hands(tmp_path, _runs):
    log, model = fresh(_runs, "links")
    log["push_force"], log["push_names"] = log.pop("hand_force"), log.pop("hand_names")
    assert_png(plots.make_plots(log, model, tmp_path, figures=["overview"])[0])


def test_logged_wall_force_is_used_in_fig6(tmp_path, _runs):
    log, model = fresh(_runs, "links")
    del log["sigma"]
    n, L = log["link_positions"].shape[:2]
    log["wall_force"] = np.zeros((n, L, 3))
    log["wall_force"][:, :, 2] = 50.0 * (log["wall_distance"][:, :, 0] < 0.05)
    assert_png(plots.make_plots(log, model, tmp_path, figures=["fig6"])[0])


def test_nan_in_a_signal_still_plots(tmp_path, _runs):
    log, model = fresh(_runs, "corner")
    log["E_total"][100:120] = np.nan
    log["ee_position"][300] = np.nan
    paths = plots.make_plots(log, model, tmp_path, figures=["fig3", "fig4"])
    assert len(paths) == 2


def test_a_run_without_walls(tmp_path, _runs):
    log, model = fresh(_runs, "joints")
    n, L = log["link_positions"].shape[:2]
    log["wall_names"] = np.array([], dtype=str)
    log["wall_distance"] = np.zeros((n, L, 0))
    log["sigma"] = np.zeros((n, L, 0))
    model = with_changes(model, walls=(), acts_on=np.zeros((L, 0), bool))
    skipped = []
    paths = plots.make_plots(log, model, tmp_path, skipped=skipped)
    assert [name for name, _ in skipped] == ["fig6"] and "restricts one axis" in skipped[0][1]
    assert {p.name for p in paths} == {"fig3_ee_position.png", "fig4_energy.png", "fig7_joint_limits.png", "overview.png"}


def test_options_choose_wall_links_and_joints(tmp_path, _runs):
    log, model = fresh(_runs, "links")
    skipped = []
    paths = plots.make_plots(
        log, model, tmp_path, figures=["fig6", "fig7"], wall="C3", links=["iiwa_link_7"], joints=[1, 2], skipped=skipped
    )
    assert len(paths) == 2 and skipped == []
    plots.make_plots(log, model, tmp_path, figures=["fig6"], wall="C9", skipped=skipped)
    assert skipped and "no wall 'C9'" in skipped[0][1]


def test_the_model_of_a_runlog(tmp_path, _runs):
    log, model = fresh(_runs, "corner")
    assert len(plots.make_plots(RunLog(log, model=model), None, tmp_path, figures=["fig4"])) == 1
