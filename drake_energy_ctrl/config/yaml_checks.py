"""Checks on a scenario file's YAML text before it is read: alias bombs and keys written twice.

``loads_scenario`` (``config/scenario.py``) runs both on the text first.  YAML
aliases (``*name``) can make a short text expand to more values than memory
holds (a "billion laughs") or refer to the value that contains them; a key
written twice in one mapping is kept once by YAML parsers, the last, so the
first is lost without a word.  Each is refused with a ``ConfigError`` of one
line.  Both walk the node graph PyYAML composes (the parser pydrake's YAML
tools are built on), without expanding the aliases.
"""

from drake_energy_ctrl.common.validation import ConfigError


#: Most values a scenario file may expand to through YAML aliases (``*name``): a scenario has a few thousand.
MAX_YAML_VALUES = 100_000


def _refuse_alias_bombs(text: str) -> None:
    """Refuse a recursive alias, and aliases that expand past ``MAX_YAML_VALUES`` values (a "billion laughs").

    The node graph is composed without expanding the aliases (an alias is the
    same node again), so this takes time linear in the text, not in what the
    aliases would expand to.
    """
    if "*" not in text:
        return  # no alias: nothing to expand
    import yaml  # PyYAML, which pydrake's YAML tools are built on

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return  # not YAML: yaml_load says so with its own message
    sizes, open_nodes = {}, set()

    def size(node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            mark = node.start_mark
            raise ConfigError(
                f"a YAML alias refers to the value that contains it (line {mark.line + 1}): "
                "a recursive alias has no end"
            )
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            n = 1 + sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            n = 1 + sum(size(v) for v in node.value)
        else:
            n = 1
        open_nodes.discard(key)
        if n > MAX_YAML_VALUES:
            raise ConfigError(
                f"YAML aliases expand to more than {MAX_YAML_VALUES} values; a scenario has a few "
                "thousand: write the values out, or alias less"
            )
        sizes[key] = n
        return n

    if root is not None:
        import sys

        limit = sys.getrecursionlimit()
        try:
            sys.setrecursionlimit(max(limit, 10_000))
            size(root)
        except RecursionError:
            raise ConfigError("the YAML nests deeper than a scenario can") from None
        finally:
            sys.setrecursionlimit(limit)


def _refuse_duplicate_keys(text: str) -> None:
    """A key written twice in one mapping: YAML parsers keep the last silently, so the first is lost; refuse it."""
    import yaml  # PyYAML, which pydrake's YAML tools are built on

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else str(key.value)
                here = f"{path}.{name}" if path else name
                if name in seen:
                    raise ConfigError(
                        f"{here}: written twice (lines {seen[name]} and {key.start_mark.line + 1}); keep one"
                    )
                seen[name] = key.start_mark.line + 1
                walk(value, here)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, f"{path}[{i}]")

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return  # not YAML: yaml_load has already said so
    walk(root, "")
