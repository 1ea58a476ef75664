"""Failures a user meets are one line, and nothing complete is lost (issue 21, item 5), through the command line.

Real sockets on 127.0.0.1, a real second process holding the output folder, a real (or failing) Graphviz.
"""

import json
import os
import shutil
import socket
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import drake_energy_ctrl
from drake_energy_ctrl.cli import LOCK_NAME, main

ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = ROOT / "diagrams" / "scenario1_multi_wall.yaml"
FRI1 = ROOT / "diagrams" / "scenario1_multi_wall_fri.yaml"
QUIET = ["--quiet", "--no-plots"]


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_version_prints_the_package_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"drake-energy-ctrl {drake_energy_ctrl.__version__}"


def test_an_fri_port_in_use_names_the_field_to_change(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        code = main(["simulate", str(FRI1), "--out", str(tmp_path / "o"), "--set", f"robot.port={port}", *QUIET])
    assert code == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"error: robot.port: FRI station cannot listen on 127.0.0.1:{port}: ")
    assert "--set robot.port=N" in line


def _run(*args, env=None):
    return subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", *args], capture_output=True, text=True,
                          timeout=600, env=env)


def _path_with(folder: Path) -> dict:
    """The environment with ``folder`` first on PATH (and no other Graphviz than what it holds)."""
    dirs = [d for d in os.environ.get("PATH", "").split(os.pathsep) if d and not (Path(d) / "dot").exists()]
    return {**os.environ, "PATH": os.pathsep.join([str(folder), *dirs])}


def _broken_dot(folder: Path) -> Path:
    """A ``dot`` that fails as a Graphviz without SVG support does."""
    folder.mkdir()
    dot = folder / "dot"
    dot.write_text("#!/bin/sh\necho 'Format: \"svg\" not recognized. Use one of: dot canon' >&2\nexit 1\n")
    dot.chmod(dot.stat().st_mode | stat.S_IXUSR)
    return folder


def test_a_broken_graphviz_is_a_note_and_the_run_writes_everything_else(tmp_path):
    out = tmp_path / "out"
    r = _run("simulate", str(SCENARIO1), "--out", str(out), "--duration", "0.2", "--quiet",
             env=_path_with(_broken_dot(tmp_path / "bin")))
    assert r.returncode == 0, r.stderr
    assert "note: Graphviz could not write diagram.svg (Format: \"svg\" not recognized" in r.stderr
    for name in ("log.npz", "log.csv", "metrics.json", "diagram.dot", "fig4_energy.png"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "diagram.svg").exists()


def test_diagram_to_svg_without_a_working_graphviz_says_so_and_keeps_the_dot(tmp_path):
    r = _run("diagram", str(SCENARIO1), "--out", str(tmp_path / "d.svg"), env=_path_with(_broken_dot(tmp_path / "bin")))
    assert r.returncode == 2
    assert _one_line(r.stderr).startswith("error: --out: Graphviz could not write d.svg")
    assert (tmp_path / "d.dot").stat().st_size > 0 and not (tmp_path / "d.svg").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    r = _run("diagram", str(SCENARIO1), "--out", str(tmp_path / "e.svg"), env=_path_with(empty))
    if shutil.which("dot", path=_path_with(empty)["PATH"]) is None:
        assert r.returncode == 2 and "Graphviz 'dot' is not installed" in _one_line(r.stderr)


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed (apt-get install graphviz)")
def test_diagram_to_svg_with_graphviz_writes_it(tmp_path):
    r = _run("diagram", str(SCENARIO1), "--out", str(tmp_path / "d.svg"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "d.svg").read_text().lstrip().startswith(("<?xml", "<svg"))


def test_diagram_out_under_a_file_or_at_a_folder_is_one_line(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["diagram", str(SCENARIO1), "--out", str(tmp_path / "f" / "d.dot")]) == 2
    assert "is a file, not a folder" in _one_line(capsys.readouterr().err)
    (tmp_path / "d.dot").mkdir()
    assert main(["diagram", str(SCENARIO1), "--out", str(tmp_path / "d.dot")]) == 2
    assert "is a folder; give a file name" in _one_line(capsys.readouterr().err)


HOLDER = textwrap.dedent("""
    import fcntl, os, sys
    fh = open(sys.argv[1], "a+")
    fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
    fh.seek(0); fh.truncate(); fh.write(f"{os.getpid()}\\n"); fh.flush()
    print("locked", flush=True)
    sys.stdin.read()
""")


def test_a_second_run_on_a_busy_out_is_refused_and_the_first_result_is_kept(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text('{"complete": true}\n')
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out / LOCK_NAME)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"  # a condition on the other process, not a delay
        code = main(["simulate", str(SCENARIO1), "--out", str(out), "--duration", "0.2", *QUIET])
        line = _one_line(capsys.readouterr().err)
    finally:
        holder.communicate("", timeout=60)
    assert code == 2
    assert line == f"error: --out: {out} is in use by another run (pid {holder.pid}); wait for it to end or " \
                   "choose another --out"
    assert json.loads((out / "metrics.json").read_text()) == {"complete": True}
    assert sorted(p.name for p in out.iterdir()) == sorted([LOCK_NAME, "metrics.json"])
    # The holder gone, the folder is free again (the lock is the system's: nothing stale is left).
    assert main(["simulate", str(SCENARIO1), "--out", str(out), "--duration", "0.2", *QUIET]) == 0
    assert "claims" in json.loads((out / "metrics.json").read_text())


def _bomb() -> str:
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, message", [
    (_bomb(), "YAML aliases expand to more than 100000 values"),
    ("name: x\nq0: &q [*q]\n", "a YAML alias refers to the value that contains it (line 2)"),
])
def test_yaml_aliases_are_bounded_and_a_recursive_one_refused(tmp_path, capsys, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main(["simulate", str(bad), "--out", str(tmp_path / "o"), *QUIET]) == 2
    assert _one_line(capsys.readouterr().err) == f"error: {bad}: {message}" + (
        "; a scenario has a few thousand: write the values out, or alias less" if "expand" in message
        else ": a recursive alias has no end")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, message", [
    (["--duration", "-1"], "fri-sim: --duration: must be >= 0 s (0: no limit), got -1.0"),
    (["--q0", "1,2"], "argument --q0: expected 7 comma-separated numbers, got '1,2'"),
])
def test_fri_sim_bad_options_are_one_line(args, message):
    r = _run("fri-sim", *args)
    assert r.returncode == 2
    assert message in _one_line(r.stderr)


def test_a_hand_that_the_run_ends_before_is_told(tmp_path):
    scenario = tmp_path / "late.yaml"
    scenario.write_text(SCENARIO1.read_text() + textwrap.dedent("""
        hands:
          - !CartesianHand {name: late, link: iiwa_link_7, contact: 1.0, path: [[0.4, 0.0, 0.6]]}
    """))
    r = _run("simulate", str(scenario), "--out", str(tmp_path / "o"), "--duration", "0.2", *QUIET)
    assert r.returncode == 0, r.stderr
    assert ("note: hands[0] (late) makes contact at 1 s, not before the run ends at 0.2 s: it never acts in this run"
            in r.stderr)


def test_a_partial_run_never_replaces_a_complete_one(tmp_path, capsys):
    """A completed run, then a failed one (FRI, no robot: it never commands) on the same --out."""
    out = tmp_path / "out"
    assert main(["simulate", str(SCENARIO1), "--out", str(out), "--duration", "0.2", *QUIET]) == 0
    complete = (out / "metrics.json").read_text()
    log_bytes = (out / "log.npz").read_bytes()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    capsys.readouterr()
    code = main(["simulate", str(FRI1), "--out", str(out), "--set", f"robot.port={port}",
                 "--set", "robot.startup_timeout=0.3", *QUIET])
    captured = capsys.readouterr()
    assert code == 1
    assert f"note: {out} holds a completed run; this failed one is written to {out / 'failed'}/" in captured.err
    assert (out / "metrics.json").read_text() == complete and (out / "log.npz").read_bytes() == log_bytes
    failed = json.loads((out / "failed" / "metrics.json").read_text())
    assert failed["run"]["status"] == "failed" and (out / "failed" / "log.npz").is_file()
    assert f"outputs in {out / 'failed'}/" in captured.out
    assert not (out / "log.parts").exists()


def test_fri_sim_names_the_peer_it_commands_and_with_client_refuses_any_other(tmp_path):
    """fri-sim --client 127.0.0.1:P: datagrams from another port are refused (and said so); P's are its peer."""
    import queue
    import threading

    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    foreign = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    foreign.bind(("127.0.0.1", 0))
    client.settimeout(60.0)
    port = client.getsockname()[1]
    sim = subprocess.Popen([sys.executable, "-m", "drake_energy_ctrl.cli", "fri-sim", "--client", f"127.0.0.1:{port}",
                            "--duration", "120"], stderr=subprocess.PIPE, text=True)
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in sim.stderr], daemon=True).start()

    def wait_for(text):
        seen = []
        while True:
            line = lines.get(timeout=60)
            seen.append(line)
            if text in line:
                return seen

    try:
        _, robot = client.recvfrom(4096)  # fri-sim's first monitoring message: now we know its address
        foreign.sendto(b"not from the client", robot)
        wait_for(f"ignoring datagrams from 127.0.0.1:{foreign.getsockname()[1]}, not the client 127.0.0.1:{port}")
        client.sendto(b"from the client", robot)
        wait_for(f"replies come from 127.0.0.1:{port}; that peer is the client it commands")
    finally:
        sim.terminate()
        sim.wait(timeout=60)
        client.close()
        foreign.close()


def test_fri_sim_client_must_be_host_and_port():
    r = _run("fri-sim", "--client", "127.0.0.1")
    assert r.returncode == 2
    assert _one_line(r.stderr) == "fri-sim: --client: must be HOST:PORT, e.g. 127.0.0.1:30200, got '127.0.0.1'"
