"""Reading config dataclasses with pydrake's ``yaml_load_typed``, errors as one line naming the field.

pydrake does the reading: defaults for fields not written, a ``!ClassName``
tag choosing a member of a ``typing.Union`` of dataclasses (an untagged
mapping is the first member, as ``yaml_dump_typed`` writes it), and the
conversion of every scalar.  Its messages, though, name only the innermost
field (``'time_step'``, not ``robot.time_step``), and a few wrong shapes it does
not refuse (a string where a list belongs is read as a list of characters).

So :func:`load_typed` first walks the data along the same dataclasses for the
shape alone (a mapping where a dataclass is, a list where a list is, known
fields and tags) and names the path of the first mismatch, with "did you
mean" for an unknown field or tag.  Then pydrake reads it; if pydrake refuses
a scalar, the walk is repeated asking pydrake about each scalar on its own, to
name the field.  The values' ranges are the dataclasses' ``validate()``.

A file may be an overlay on another: ``load_typed(schema, raw, defaults=base)``
reads ``raw`` over the dataclass ``base`` (pydrake's ``yaml_load_typed(...,
defaults=...)``: fields not written keep the base's values, sections merge
field by field, a list replaces the base's list, a tagged entry of the same
type merges into the base's and one of another type replaces it).

Field paths (``wall_field.stiffness``, ``walls[0].activation_distance``,
``robot.port``) name one value of the data; :func:`set_path` sets one, as
``--set PATH=VALUE`` and the sweeps do.
"""

import dataclasses
import functools
import re
import typing

from pydrake.common.yaml import yaml_dump, yaml_load_typed

from drake_energy_ctrl.common.validation import ConfigError, suggest

#: What a scalar of each type must be, for the message when pydrake refuses one.
_SCALAR = {
    float: "must be a number",
    int: "must be an integer",
    bool: "must be true or false",
    str: "must be a string",
}

#: The key under which pydrake's ``yaml_load`` reports a mapping's ``!Tag``.
_TAG = "_tag"


def load_typed(schema: type, raw: dict, defaults=None):
    """``raw`` (from ``pydrake.common.yaml.yaml_load``) read into the dataclass ``schema``.

    ``defaults``: an instance of ``schema`` that ``raw`` overlays (a base
    file); None: the dataclass defaults.  Raises ``ConfigError`` with one line
    ``path.to.field: what is wrong, got value``.
    """
    problem = _problem(raw, schema, "", scalars=False, base=defaults)
    if problem is None:
        try:
            if defaults is None:
                return yaml_load_typed(schema=schema, data=yaml_dump(raw))
            return yaml_load_typed(schema=schema, data=yaml_dump(raw), defaults=defaults)
        except Exception as e:  # pydrake raises RuntimeError, ValueError or TypeError
            text = str(e).strip()
            problem = _problem(raw, schema, "", scalars=True, base=defaults) or (
                text.splitlines()[0] if text else type(e).__name__
            )
    raise ConfigError(problem)


# ----------------------------------------------------------------------------
# Field paths

_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_path(path: str) -> list:
    """``walls[0].activation_distance`` -> ``["walls", 0, "activation_distance"]``; ``ConfigError`` if malformed."""
    steps = []
    for part in str(path).split("."):
        m = _STEP.fullmatch(part)
        if not m:
            raise ConfigError(f"path: {path!r} is not a field path like wall_field.stiffness or walls[0].stiffness")
        steps.append(m.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return steps


def format_path(steps) -> str:
    """``["walls", 0, "stiffness"]`` -> ``walls[0].stiffness``."""
    out = ""
    for s in steps:
        out += f"[{s}]" if isinstance(s, int) else (f".{s}" if out else s)
    return out


def set_path(raw: dict, path: str, value) -> None:
    """Set ``path`` in the scenario file's data ``raw`` (from ``yaml_load``), making missing sections."""
    steps = parse_path(path)
    node = raw
    for i, (step, nxt) in enumerate(zip(steps[:-1], steps[1:])):
        where = format_path(steps[: i + 1])
        if isinstance(step, int):
            if not isinstance(node, list) or step >= len(node):
                raise ConfigError(f"{where}: the scenario has no entry {step} here")
            node = node[step]
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"{where}: not a section of the scenario")
            if step not in node or node[step] is None:
                if isinstance(nxt, int):
                    raise ConfigError(f"{where}: the scenario file does not write this list")
                node[step] = {}
            node = node[step]
    last = steps[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ConfigError(f"{format_path(steps)}: the scenario has no entry {last} here")
    elif not isinstance(node, dict):
        raise ConfigError(f"{format_path(steps)}: not a section of the scenario")
    node[last] = value


def _is_struct(schema) -> bool:
    """A dataclass, or a pydrake struct bound from C++ (``MultibodyPlantConfig``: its ``__fields__``)."""
    return dataclasses.is_dataclass(schema) or (isinstance(schema, type) and hasattr(schema, "__fields__"))


def fields_of(cls: type) -> dict:
    """The dataclass's fields and their (resolved) types; ``ClassVar`` constants are not fields."""
    if not dataclasses.is_dataclass(cls):  # a pydrake struct
        return {f.name: f.type for f in cls.__fields__}
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def tag_of(cls: type) -> str:
    """The YAML tag that selects ``cls`` in a union: ``!`` and the class name."""
    return f"!{cls.__name__}"


def _join(path: str, key) -> str:
    return f"{path}.{key}" if path else str(key)


def _problem(value, schema, path: str, scalars: bool, base=None) -> typing.Optional[str]:
    """The first mismatch between ``value`` and ``schema`` as ``path: message``, or None.

    ``base``: the value ``value`` overlays (a base file's), or None.
    """
    if schema is typing.Any:
        return None
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin is typing.Union:
        members = [a for a in args if a is not type(None)]
        if value is None and len(members) < len(args):
            return None
        if len(members) == 1:
            return _problem(value, members[0], path, scalars, base)
        return _union_problem(value, members, path, scalars, base)
    if _is_struct(schema):
        if isinstance(value, dict) and _TAG in value:
            return f"{path or 'scenario'}: takes no type tag, got {value[_TAG]}"
        return _fields_problem(value, schema, path, scalars, base)
    if origin is list:
        if not isinstance(value, list):
            return f"{path}: must be a list, got {value!r}"
        for i, item in enumerate(value):
            problem = _problem(item, args[0], f"{path}[{i}]", scalars)
            if problem:
                return problem
        return None
    if origin is dict:
        if not isinstance(value, dict) or _TAG in value:
            return f"{path}: must be a mapping, got {value!r}"
        for key, item in value.items():
            problem = _problem(item, args[1], _join(path, key), scalars)
            if problem:
                return problem
        return None
    if scalars and schema in _SCALAR and not _pydrake_reads(schema, value):
        return f"{path}: {_SCALAR[schema]}, got {value!r}"
    return None


def _fields_problem(value, cls, path: str, scalars: bool, base=None) -> typing.Optional[str]:
    if not isinstance(value, dict):
        return f"{path or 'scenario'}: must be a mapping of fields, got {value!r}"
    fields = fields_of(cls)
    for key, item in value.items():
        if key == _TAG:
            continue
        if key not in fields:
            return f"{_join(path, key)}: unknown field{suggest(key, fields)}"
        problem = _problem(item, fields[key], _join(path, key), scalars, getattr(base, key, None))
        if problem:
            return problem
    return None


def _union_problem(value, members: list, path: str, scalars: bool, base=None) -> typing.Optional[str]:
    tags = [tag_of(m) for m in members]
    if not isinstance(value, dict):
        return f"{path}: must be one of {', '.join(tags)} (e.g. {tags[0]} {{...}}), got {value!r}"
    tag = value.get(_TAG)
    if tag is None and base is not None and type(base) in members and type(base) is not members[0]:
        # An untagged entry is the first member, whatever the base had: say so rather than drop the base's type.
        return (
            f"{path}: the base is {tag_of(type(base))}; an overlay entry without a tag is {tags[0]}: "
            f"write {path}: {tag_of(type(base))} {{...}} to change the base's fields"
        )
    if tag is not None and tag not in tags:
        return f"{path}: unknown type {tag}{suggest(tag, tags, 'types')}"
    chosen = members[tags.index(tag)] if tag is not None else members[0]
    if tag is None:  # an untagged entry of another member's fields: say which tag it needs
        unknown = [k for k in value if k not in fields_of(chosen)]
        fits = [m for m in members[1:] if set(value) <= set(fields_of(m))]
        if unknown and fits:
            return (
                f"{_join(path, unknown[0])}: unknown field of {tags[0]} (an untagged entry); tag it {tag_of(fits[0])}"
            )
        owners = [m for m in members[1:] if unknown and unknown[0] in fields_of(m)]
        if unknown and owners:
            return (
                f"{_join(path, unknown[0])}: unknown field of {tags[0]}, the station this entry is; "
                f"{unknown[0]} is a field of {', '.join(tag_of(m) for m in owners)}"
            )
    same = base if base is not None and type(base) is chosen else None
    return _fields_problem({k: v for k, v in value.items() if k != _TAG}, chosen, path, scalars, same)


@functools.lru_cache(maxsize=None)
def _probe(schema: type) -> type:
    """A one-field dataclass to ask pydrake whether it reads a scalar as ``schema``."""
    return dataclasses.make_dataclass("Probe", [("value", schema, dataclasses.field(default=None))])


def _pydrake_reads(schema: type, value) -> bool:
    try:
        yaml_load_typed(schema=_probe(schema), data=yaml_dump({"value": value}))
    except Exception:
        return False
    return True
