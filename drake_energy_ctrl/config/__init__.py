"""Typed configuration of a run, read with pydrake's YAML tools.

- ``scenario``: ``Scenario`` and its sections, ``load_scenario``, ``validate_scenario``;
- ``robot``: the stations a scenario's ``robot:`` names (``!Sim``, ``!Fri``, ``!Lcm``);
- ``people``: hands and pushes (``!CartesianHand``, ``!JointHand``, ``!CartesianPush``, ``!JointPush``);
- ``tool``: a tool on the flange (mass, inertia, ``!Box``/``!Cylinder``/``!Sphere``/``!Capsule`` shapes, TCP frame);
- ``loading``: ``yaml_load_typed`` with one-line errors naming the field;
- ``model_checks``: the checks against the robot model.

The wall shapes (``!Rectangle``, ``!Plane``) are registered in
``drake_energy_ctrl.constraints.shapes``.  ``drake_energy_ctrl.scenario`` is the
public entry point.
"""
