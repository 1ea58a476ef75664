"""Render Drake's ``.. pydrake_system::`` blocks as a port listing.

Drake's own documentation draws these blocks (a system's name, input and output
ports, written as YAML in its docstring) as a box diagram; here each one becomes
a small table: the inputs on the left, the system in the middle, the outputs on
the right.  A port written ``name (optional)`` keeps its note.  A block whose
content is not that YAML is an error of the docstring, reported as a warning
with the block's text (and so fails a ``-W`` build).
"""

from docutils import nodes
from docutils.parsers.rst import Directive
import yaml

__version__ = "1.0"


def _ports(value, key):
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(p, (str, int, float)) for p in value):
        raise ValueError(f"{key} must be a list of port names, got {value!r}")
    return [str(p) for p in value]


class PydrakeSystem(Directive):
    has_content = True

    def run(self):
        text = "\n".join(self.content)
        try:
            spec = yaml.safe_load(text) or {}
            if not isinstance(spec, dict) or "name" not in spec:
                raise ValueError("a pydrake_system block needs a 'name' and its ports")
            unknown = set(spec) - {"name", "input_ports", "output_ports"}
            if unknown:
                raise ValueError(f"unknown keys {sorted(unknown)}")
            inputs = _ports(spec.get("input_ports"), "input_ports")
            outputs = _ports(spec.get("output_ports"), "output_ports")
        except (yaml.YAMLError, ValueError) as err:
            message = self.state_machine.reporter.warning(
                f"pydrake_system: {err}", nodes.literal_block(text, text), line=self.lineno)
            return [message]

        table = nodes.table(classes=["pydrake-system"])
        group = nodes.tgroup(cols=3)
        table += group
        for width in (2, 2, 2):
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        group += head
        row = nodes.row()
        for title in ("input ports", "system", "output ports"):
            row += nodes.entry("", nodes.paragraph(text=title))
        head += row
        body = nodes.tbody()
        group += body
        row = nodes.row()
        for cell in (inputs, None, outputs):
            entry = nodes.entry()
            if cell is None:
                entry += nodes.paragraph("", "", nodes.strong(text=str(spec["name"])))
            else:
                for port in cell:
                    entry += nodes.paragraph("", "", nodes.literal(text=port))
            row += entry
        body += row
        return [table]


def setup(app):
    app.add_directive("pydrake_system", PydrakeSystem)
    return {"version": __version__, "parallel_read_safe": True, "parallel_write_safe": True}
