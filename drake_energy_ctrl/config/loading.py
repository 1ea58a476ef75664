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
"""

import dataclasses
import functools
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


def load_typed(schema: type, raw: dict):
    """``raw`` (from ``pydrake.common.yaml.yaml_load``) read into the dataclass ``schema``.

    Raises ``ConfigError`` with one line ``path.to.field: what is wrong, got value``.
    """
    problem = _problem(raw, schema, "", scalars=False)
    if problem is None:
        try:
            return yaml_load_typed(schema=schema, data=yaml_dump(raw))
        except Exception as e:  # pydrake raises RuntimeError, ValueError or TypeError
            text = str(e).strip()
            problem = _problem(raw, schema, "", scalars=True) or (text.splitlines()[0] if text else type(e).__name__)
    raise ConfigError(problem)


def fields_of(cls: type) -> dict:
    """The dataclass's fields and their (resolved) types; ``ClassVar`` constants are not fields."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def tag_of(cls: type) -> str:
    """The YAML tag that selects ``cls`` in a union: ``!`` and the class name."""
    return f"!{cls.__name__}"


def _join(path: str, key) -> str:
    return f"{path}.{key}" if path else str(key)


def _problem(value, schema, path: str, scalars: bool) -> typing.Optional[str]:
    """The first mismatch between ``value`` and ``schema`` as ``path: message``, or None."""
    if schema is typing.Any:
        return None
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin is typing.Union:
        members = [a for a in args if a is not type(None)]
        if value is None and len(members) < len(args):
            return None
        if len(members) == 1:
            return _problem(value, members[0], path, scalars)
        return _union_problem(value, members, path, scalars)
    if dataclasses.is_dataclass(schema):
        if isinstance(value, dict) and _TAG in value:
            return f"{path or 'scenario'}: takes no type tag, got {value[_TAG]}"
        return _fields_problem(value, schema, path, scalars)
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


def _fields_problem(value, cls, path: str, scalars: bool) -> typing.Optional[str]:
    if not isinstance(value, dict):
        return f"{path or 'scenario'}: must be a mapping of fields, got {value!r}"
    fields = fields_of(cls)
    for key, item in value.items():
        if key == _TAG:
            continue
        if key not in fields:
            return f"{_join(path, key)}: unknown field{suggest(key, fields)}"
        problem = _problem(item, fields[key], _join(path, key), scalars)
        if problem:
            return problem
    return None


def _union_problem(value, members: list, path: str, scalars: bool) -> typing.Optional[str]:
    tags = [tag_of(m) for m in members]
    if not isinstance(value, dict):
        return f"{path}: must be one of {', '.join(tags)} (e.g. {tags[0]} {{...}}), got {value!r}"
    tag = value.get(_TAG)
    if tag is not None and tag not in tags:
        return f"{path}: unknown type {tag}{suggest(tag, tags, 'types')}"
    chosen = members[tags.index(tag)] if tag is not None else members[0]
    if tag is None:  # an untagged entry of another member's fields: say which tag it needs
        unknown = [k for k in value if k not in fields_of(chosen)]
        fits = [m for m in members[1:] if set(value) <= set(fields_of(m))]
        if unknown and fits:
            return (f"{_join(path, unknown[0])}: unknown field of {tags[0]} (an untagged entry); "
                    f"tag it {tag_of(fits[0])}")
    return _fields_problem({k: v for k, v in value.items() if k != _TAG}, chosen, path, scalars)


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
