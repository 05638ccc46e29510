"""Sphinx configuration of the uuv-marl documentation.

Build: ``python -m sphinx -W -b html docs OUT`` (warnings are errors).  The scenario file
reference, the observation table and the CLI reference are generated at build time from the
code (``docs/_ext/uuv_docs.py``), so they cannot drift from it.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))  # the package of this checkout, not an installed copy

import uuv_marl  # noqa: E402

project = "uuv-marl"
author = "uuv-marl contributors"
copyright = "uuv-marl contributors"
release = uuv_marl.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "uuv_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
html_theme = "furo"
html_title = "uuv-marl"
templates_path: list[str] = []

autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {"members": False}
nitpicky = False
