"""Import paths of version 0.1, kept working for one release (the package is now in folders by layer).

``import drake_energy_ctrl.builder`` still gives the module now at
``drake_energy_ctrl.wiring.builder`` (the same module object), with a
``DeprecationWarning`` that names the new path.  Installed by the package's
``__init__``; it imports nothing of the package until an old path is asked for.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: Old module path (below ``drake_energy_ctrl.``) -> new one; a moved package carries its submodules.
MOVED = {
    "validation": "common.validation",
    "model": "robot.model",
    "kinematics": "robot.kinematics",
    "body_geometry": "robot.body_geometry",
    "terms": "control.terms",
    "controller": "control.controller",
    "command_hold": "control.command_hold",
    "desired_pose": "control.desired_pose",
    "fri": "stations.fri",
    "stations.fri_client": "stations.fri.client",
    "stations.fri_reply": "stations.fri.reply",
    "stations.fri_records": "stations.fri.records",
    "stations.fri_checks": "stations.fri.checks",
    "stations.fri_station": "stations.fri.station",
    "hands": "people.hands",
    "pushes": "people.pushes",
    "viz.view": "wiring.view",
    "run_model": "wiring.run_model",
    "builder": "wiring.builder",
    "logs": "wiring.logs",
    "metrics": "analysis.metrics",
    "plots": "analysis.plots",
    "run": "studies.run",
    "runner": "studies.runner",
    "reproduce": "studies.reproduce",
    "sweep": "studies.sweep",
    "sweep_task": "studies.sweep_task",
    "tune": "studies.tune",
    "trials": "studies.trials",
    "edge": "studies.edge",
    "controller_periods": "studies.controller_periods",
    "scenario": "config",
}

_PREFIX = __name__.rpartition(".")[0] + "."


def new_name(fullname: str) -> str | None:
    """The module path now holding the 0.1 module ``fullname``, or None if it did not move."""
    if not fullname.startswith(_PREFIX):
        return None
    old = fullname[len(_PREFIX) :]
    for moved, new in sorted(MOVED.items(), key=lambda kv: -len(kv[0])):
        if old == moved or old.startswith(moved + "."):
            return _PREFIX + new + old[len(moved) :]
    return None


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path=None, target=None):
        new = new_name(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        new = new_name(spec.name)
        warnings.warn(
            f"{spec.name} moved to {new}; the old path goes away in the next release", DeprecationWarning, stacklevel=2
        )
        return importlib.import_module(new)

    def exec_module(self, module):
        # The module is the new one, already executed: register it under its old name too.
        pass


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.append(_Alias())
