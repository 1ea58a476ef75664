"""The command line's checks of its options, before anything runs, and the lock on an ``--out`` folder.

Bad input is a ``_BadInput`` with one line naming the option and the value,
which :func:`drake_energy_ctrl.cli.main` prints after ``error:`` and turns into
exit status 2 (``EXIT_BAD_INPUT``); ``EXIT_OK`` (0) and ``EXIT_FAILED`` (1) are
the other two.  Checked here: the scenario file with its ``--set`` settings
(:func:`_load`, through ``config.load_scenario``), ``--duration``, ``--out``
(a folder that can be made and written, tried with a temporary folder),
``--controller-period`` (a whole number of plant steps of a simulated robot,
``config/robot.py``) and ``--workers`` / ``--scheduler`` (the runner's engine,
``studies/runner.py``).

A run holds ``--out/.drake-energy-ctrl.lock`` (``LOCK_NAME``) with
``fcntl.flock`` while the command runs (:func:`_lock_out_dir`); the system
releases it when the process ends, however it ends, and ``main`` releases it
when the command returns (:func:`_release_locks`).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path


EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _load(path: str, settings=()):
    """The scenario file (an overlay on its ``base:``) with the ``--set PATH=VALUE`` settings applied."""
    from drake_energy_ctrl.config import load_scenario

    return load_scenario(path, settings=settings or ())


def _check_duration(duration, scenario_duration=None) -> None:
    """``--duration``: a finite number of seconds > 0 (and not longer than the scenario's limit)."""
    from drake_energy_ctrl.config.scenario import MAX_DURATION

    if duration is not None and not 0 < duration <= MAX_DURATION:
        raise _BadInput(f"--duration: must be > 0 and at most {MAX_DURATION:g} s, got {duration}")


def _check_out_dir(out: Path) -> Path:
    """``--out``: a folder that exists or can be made and written, checked before anything runs."""
    if out.exists() and not out.is_dir():
        raise _BadInput(f"--out: {out} is a file, not a folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise _BadInput(f"--out: {parent} is a file, so {out} cannot be made")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _BadInput(f"--out: cannot write in {parent}")
    try:  # permissions are not the whole story (root, read-only or special file systems): try it
        tempfile.TemporaryDirectory(dir=parent).cleanup()
    except OSError as error:
        raise _BadInput(f"--out: cannot write in {parent} ({error.strerror})") from None
    return out


#: The lock file a run holds in its --out folder while it runs.
LOCK_NAME = ".drake-energy-ctrl.lock"
_held_locks = []  # open lock files of the command running: released when it ends


def _release_locks() -> None:
    import fcntl

    while _held_locks:
        fh = _held_locks.pop()
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
        finally:
            fh.close()


def _lock_out_dir(out: Path) -> None:
    """Hold ``out``'s lock until the command ends (``main``), or refuse: another run is writing there.

    The lock is ``fcntl.flock`` on ``out/.drake-energy-ctrl.lock``: the system
    releases it when the process ends, however it ends, so a killed run leaves
    no stale lock; the file keeps the holder's pid for the message.
    """
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    try:
        fh = open(path, "a+")
    except OSError as e:
        raise _BadInput(f"--out: cannot write in {out} ({e.strerror})") from None
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "unknown"
        fh.close()
        raise _BadInput(
            f"--out: {out} is in use by another run (pid {holder}); wait for it to end or choose another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _held_locks.append(fh)


def _with_controller_period(scenario, period):
    """``--controller-period``: the simulated robot's controller period (``robot: !Sim {controller_period}``)."""
    if period is None:
        return scenario
    from drake_energy_ctrl.config.robot import hold_steps
    from drake_energy_ctrl.common.validation import ConfigError

    if not scenario.simulated:
        raise _BadInput(
            f"--controller-period: sets the simulated robot's controller period (robot: !Sim); "
            f"this scenario's robot is !{type(scenario.robot).__name__}"
        )
    try:
        hold_steps(period, scenario.robot.time_step)
    except ConfigError as e:
        raise _BadInput(f"--controller-period{str(e).removeprefix('controller_period')}") from None
    return dataclasses.replace(scenario, robot=dataclasses.replace(scenario.robot, controller_period=period))


def _engine(args):
    """The runner's engine from ``--workers`` / ``--scheduler`` (drake_energy_ctrl.studies.runner)."""
    from drake_energy_ctrl.studies.runner import Engine

    if args.workers is not None and args.workers < 0:
        raise _BadInput(f"--workers: must be >= 0 (0: serial), got {args.workers}")
    try:
        engine = Engine(workers=args.workers, scheduler=args.scheduler)
    except ValueError as e:
        raise _BadInput(f"--{e}") from None
    if not engine.serial:
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise _BadInput(
                "--workers: Dask is not installed (pip install 'drake-energy-ctrl[dist]'); "
                "--workers 0 runs in this process"
            )
    return engine


class _BadInput(Exception):
    pass
