"""Sphinx configuration of the drake-energy-ctrl docs site.

Build from the repository root (warnings are errors):

    sphinx-build -W --keep-going -b html docs docs/_build/html
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))

import drake_energy_ctrl  # noqa: E402

project = "drake-energy-ctrl"
author = "the drake-energy-ctrl developers"
copyright = "2026, the drake-energy-ctrl developers"
release = drake_energy_ctrl.__version__
version = release

extensions = [
    "myst_parser",            # the pages are Markdown (MyST)
    "sphinx.ext.autodoc",     # the API reference from the docstrings (reST)
    "sphinx.ext.napoleon",    # "Args:" / "Returns:" sections in the docstrings
    "sphinx.ext.mathjax",
    "pydrake_system",         # docs/_ext/pydrake_system.py: Drake's port blocks in the docstrings
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autoclass_content = "class"
# A docstring's cross-references to names of pydrake and numpy are not resolved (no intersphinx:
# the build needs no network); they render as code.
nitpicky = False
suppress_warnings = [
    # Dataclass fields documented by both the class and autodoc's attribute entry.
    "autodoc.duplicate_object",
]

try:
    import furo  # noqa: F401
    html_theme = "furo"
except ImportError:  # the docs build without the theme too
    html_theme = "alabaster"
html_title = f"drake-energy-ctrl {release}"
html_static_path = []

# "Attributes:" sections of the docstrings as fields of their class, not as a second
# description of each dataclass field.
napoleon_use_ivar = True
