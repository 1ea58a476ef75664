"""The cell in Meshcat: walls, activation bands, the arm, the constrained points, the target and live values.

``add_cell_view(builder, built, meshcat)`` (called by ``builder.build_diagram``
when it is given a Meshcat) draws, on simulation and on hardware alike:

- ``walls/<name>`` and ``bands/<name>``: every wall by its shape type and its
  activation band (``viz.walls``);
- ``robot/...``: the arm, from the simulated plant's geometry or, for
  ``robot: !Fri | !Lcm``, from a visualisation plant driven by the measured
  joint positions (``viz.robot``);
- ``points/<point>``, ``desired``, ``trail/<k>``: the constrained points
  coloured by sigma, the desired pose as a triad, a trail of the end effector
  (``viz.cell``);
- ``values/<name>``: lambda, beta, E_total, the closest wall distance and the
  fault flag (``viz.values``).

``viz.interactive`` adds the sliders of ``--interactive``; ``viz.replay``
writes ``replay.html``; ``viz.view`` is ``drake-energy-ctrl view``.
"""

from drake_energy_ctrl.viz.scene import add_cell_view, make_meshcat

__all__ = ["add_cell_view", "make_meshcat"]
