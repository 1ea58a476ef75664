"""``drake-energy-ctrl reproduce``: the report, the figures, and the measured edge.

The reproduction of the whole paper takes minutes; here every scenario is cut
at 0.4 s (the claims that need the whole run then fail, and the report must say
they were not exercised rather than blame the paper), and the edge is measured
for one case with one bisection step.  The edge itself is checked against
physics: with C1's field switched off, the motion spring alone holds at most
sqrt(2 E_max Kt) = 89.4 N; with the field on, the wall holds more.
"""

import json
import math
from pathlib import Path
import subprocess
import sys

import pytest

from drake_energy_ctrl.studies.edge import EdgeCase, wall_force_edge
from drake_energy_ctrl.studies.reproduce import (CONTROLLERS, EDGE_CONTROLLERS, FRICTIONS, SCENARIOS, controller_file, reproduce,
                                         scenario_file, with_controller)
from drake_energy_ctrl.config import load_scenario


@pytest.fixture(scope="module")
def short_reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    data = reproduce(out, duration=0.4, edge=True, edge_steps=1, progress=False,
                     edge_cases=(("3", {"joint": 6, "side": "upper"}),))
    return out, data


def test_every_scenario_runs_on_both_plants_with_both_controllers_into_its_own_folder(short_reproduction):
    out, data = short_reproduction
    assert len(data["runs"]) == len(SCENARIOS) * len(FRICTIONS) * len(CONTROLLERS)
    for spec in SCENARIOS:
        for friction, controller in ((f, c) for f in FRICTIONS for c in CONTROLLERS):
            scenario = load_scenario(controller_file(spec, controller))
            folder = out / scenario_file(spec.file).stem / friction / controller
            metrics = json.loads((folder / "metrics.json").read_text())
            assert metrics["run"]["simulated_time_s"] == pytest.approx(0.4)
            assert len(metrics["claims"]) == len(scenario.claims)
            for figure in scenario.figures:
                png = folder / {"fig3": "fig3_ee_position.png", "fig4": "fig4_energy.png", "fig6": "fig6_link_walls.png",
                                "fig7": "fig7_joint_limits.png", "overview": "overview.png"}[figure]
                assert png.stat().st_size > 10_000, png


def test_zone_damping_is_on_only_in_the_second_controller(short_reproduction):
    out, _ = short_reproduction
    from drake_energy_ctrl.wiring.logs import load_log

    for friction in FRICTIONS:
        paper = load_log(out / "scenario2_multi_link" / friction / "paper" / "log.npz").model
        zone = load_log(out / "scenario2_multi_link" / friction / "zone_damping" / "log.npz").model
        assert paper.wall_zone_damping == 0.0 and paper.joint_zone_damping == 0.0
        assert zone.wall_zone_damping == 400.0 and zone.joint_zone_damping == 50.0


def test_each_plant_has_its_friction(short_reproduction):
    out, _ = short_reproduction
    for friction in FRICTIONS:
        for controller in CONTROLLERS:
            metrics = json.loads((out / "scenario1_multi_wall" / friction / controller / "metrics.json").read_text())
            assert metrics["run"]["friction"] == friction


def test_the_energy_table_is_the_logged_peaks(short_reproduction):
    import numpy as np

    from drake_energy_ctrl.wiring.logs import load_log

    out, data = short_reproduction
    text = (out / "report.md").read_text()
    table = text.split("## Energy: what the bound counts")[1].split("##")[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == len(data["runs"])
    for r in data["runs"]:
        log = load_log(Path(r["out"]) / "log.npz")
        assert r["energy"]["E_total"] == float(np.max(log["E_total"]))
        assert r["energy"]["E_fields"] == float(np.max(log["E_fields"]))
        # E_fields counts what E_total does and the fields on top.
        assert r["energy"]["E_fields"] >= r["energy"]["E_total"] - 1e-12
        label = f"| {r['key']} | {r['friction']} friction | {r['controller'].replace('_', ' ')} | "
        assert any(row.startswith(label) and f"{r['energy']['E_fields']:.3f}" in row for row in rows), label


def test_report_has_the_claim_table_for_both_controllers(short_reproduction):
    out, data = short_reproduction
    text = (out / "report.md").read_text()
    columns = " | ".join(f"{f} friction, {c.replace('_', ' ')}: measured | verdict" for f in FRICTIONS for c in CONTROLLERS)
    assert f"| scenario | claim | the paper's statement | bound | {columns} |" in text
    assert "published friction, body: measured" in columns and "none friction, paper: measured" in columns
    rows = [line for line in text.splitlines() if line.startswith("| ") and "`" in line.split("|")[2]]
    # Every claim any controller's file lists, once per scenario (the shipped files add the body's).
    n_claims = sum(len({c["name"] for r in data["runs"] if r["key"] == s.key for c in r["claims"]}) for s in SCENARIOS)
    assert len(rows) == n_claims
    # One row: the paper's words, the bound, both verdicts.
    row = next(r for r in rows if r.startswith("| 2:") and "`min_wall_distance`" in r)
    assert "none of the respective links violate the constraint C3" in row
    assert row.count("pass") == 2 * len(CONTROLLERS) and "> 0.0 mm" in row  # both plants, every controller
    # Cut at 0.4 s, the return claims were not exercised: listed as such, not as the paper's fault.
    assert "## Claims these runs did not exercise" in text
    missed = text.split("## Claims these runs did not exercise")[1].split("## The measured edge")[0]
    assert "`return_time`" in missed
    disagreed = text.split("## Where the physics disagreed with the paper")[1].split("##")[0]
    assert "`return_time`" not in disagreed


def test_report_has_the_edge_and_links_the_figures(short_reproduction):
    out, data = short_reproduction
    text = (out / "report.md").read_text()
    edge = text.split("## The measured edge")[1].split("## Runs and figures")[0]
    assert "joint 6 (upper limit)" in edge and "N m" in edge and "rad/s" in edge
    assert [e["controller"] for e in data["edges"]] == list(EDGE_CONTROLLERS)
    assert "(scenario2_multi_link/none/zone_damping/fig6_link_walls.png)" in text
    assert "(scenario2_multi_link/published/zone_damping/fig6_link_walls.png)" in text
    assert json.loads((out / "report.json").read_text())["duration_cap_s"] == 0.4


def test_the_spring_alone_holds_at_most_its_static_limit_and_the_wall_more():
    # The edge pushes the link origin: the paper's walls on the origins.
    s = with_controller(load_scenario(scenario_file("scenario1_multi_wall.yaml")), "paper")
    limit = math.sqrt(2 * s.controller.E_max * s.controller.Kt[0][0])  # 89.4 N: sqrt(2 E_max Kt)
    steps = 6
    off = with_controller(load_scenario(scenario_file("scenario1_multi_wall.yaml")), "paper")
    off.walls[0].stiffness = 0.0  # C1's field off: only the motion spring resists
    spring = wall_force_edge(EdgeCase(off, "C1 off", wall="C1", link="iiwa_link_7"), steps=steps)
    assert 0.9 * limit <= spring.held <= limit, spring.trials
    assert spring.failed <= limit + 400.0 / 2**steps
    wall = wall_force_edge(EdgeCase(s, "C1", wall="C1", link="iiwa_link_7"), steps=3)
    assert wall.held > spring.failed, wall.trials


def test_cli_refuses_bad_options_with_one_line(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", "reproduce", "--out", str(tmp_path), *args],
                              capture_output=True, text=True, timeout=120)

    for args, message in ((["--scenarios", "1,7"], "--scenarios: unknown scenario '7'"),
                          (["--duration", "0"], "--duration: must be > 0"),
                          (["--edge-steps", "0"], "--edge-steps: must be >= 1"),
                          (["--jobs", "0"], "--jobs: must be >= 1")):
        r = run(*args)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        lines = [line for line in r.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith(f"error: {message}"), r.stderr
    assert not any(tmp_path.iterdir())  # refused before anything ran


def test_the_paper_controllers_run_the_papers_geometry_and_body_contact_the_shipped_files():
    import numpy as np

    one = next(s for s in SCENARIOS if s.key == "1")
    paper = load_scenario(controller_file(one, "paper"))
    shipped = load_scenario(controller_file(one, "body"))
    assert controller_file(one, "zone_damping") == controller_file(one, "paper") != controller_file(one, "body")
    assert paper.wall_field.contact == "origins" and shipped.wall_field.contact == "body"
    # The paper's C1 stands at x = 0.5 m; the shipped one further out, where the arm's body fits.
    assert np.allclose(np.asarray(paper.walls[0].shape.corners)[:, 0], 0.5)
    assert np.all(np.asarray(shipped.walls[0].shape.corners)[:, 0] > 0.5)
    # A scenario without walls has one file for every controller.
    three = next(s for s in SCENARIOS if s.key == "3")
    assert controller_file(three, "paper") == controller_file(three, "body") == scenario_file(three.file)
