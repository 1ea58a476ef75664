"""The wall shapes a scenario can name: ``shape: !Rectangle {...}``, ``!Plane {...}``, ``!Sphere {...}``,
``!Box {...}``, ``!Cylinder {...}`` or ``!KeepInBox {...}``.

Each shape is a config dataclass in the module of the geometry it builds
(``rectangle.Rectangle``, ``plane.Plane``, ``sphere.Sphere``), with

- fields of plain types, read by pydrake's ``yaml_load_typed``; the YAML tag
  is the class name (``!Rectangle``);
- ``validate(name)``: raise ``ConfigError`` naming its field (``corners: ...``);
- ``build(name)``: the ``Wall`` it describes, named ``name``.

The scenario's wall-shape type is the ``typing.Union`` of :data:`SHAPES`; the
first one is the shape of an untagged ``shape:`` mapping.  A new shape is its
own module plus one entry here.
"""

import dataclasses
import typing

from drake_energy_ctrl.constraints.box import Box
from drake_energy_ctrl.constraints.cylinder import Cylinder
from drake_energy_ctrl.constraints.keep_in_box import KeepInBox
from drake_energy_ctrl.constraints.plane import Plane
from drake_energy_ctrl.constraints.rectangle import Rectangle
from drake_energy_ctrl.constraints.sphere import Sphere


def _registered(*shapes: type) -> tuple:
    """Check each shape's interface; resolve postponed annotations for pydrake's YAML reader.

    ``yaml_load_typed`` reads ``dataclasses.fields(cls)[i].type`` as written, which
    is a string in a module with ``from __future__ import annotations``.
    """
    for cls in shapes:
        methods = all(callable(getattr(cls, m, None)) for m in ("validate", "build"))
        if not dataclasses.is_dataclass(cls) or not methods:
            raise TypeError(f"wall shape {cls!r} must be a dataclass with validate(name) and build(name)")
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            f.type = hints[f.name]
    return tuple(shapes)


#: Registered wall shapes (config dataclasses); the first is the default.
SHAPES = _registered(
    Rectangle,
    Plane,
    Sphere,
    Box,
    Cylinder,
    KeepInBox,
)

#: The type of a wall's ``shape`` field: one of :data:`SHAPES`, chosen by its YAML tag.
WallShape = typing.Union[SHAPES]
