"""Sphinx configuration of the formation_env documentation (``make docs``).

The pages are Markdown (MyST); the API reference is generated from the docstrings by autodoc,
autosummary and napoleon. The build is offline: no intersphinx, no remote images.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

project = "formation_env"
author = "formation_env developers"
copyright = "2026, formation_env developers"
release = version = "0.1.0"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "scenario_catalogue",
    "api_pages",
    "short_refs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

# MyST: GitHub's heading anchors, so that links such as ``metrics.md#benchmark-cells`` work
# both on GitHub and in the site.
myst_heading_anchors = 4
myst_enable_extensions = ["colon_fence"]

# autodoc / napoleon: one page per module (api_pages.py writes them), members defined there.
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True  # defaults as written (``make_env``, not ``<function make_env>``)
napoleon_google_docstring = True
napoleon_numpy_docstring = False  # the docstrings are Google style; "Arguments\n---" is a table
napoleon_use_ivar = True  # an Attributes section documents fields, not second copies of them

# Broken cross-references fail the build (``-W``): ours are checked (short_refs.py resolves
# bare names the docstrings use); other libraries' have no inventory here (the build is
# offline), so references to them are not.
nitpicky = True

html_theme = "furo"
html_title = "formation_env"
html_static_path: list[str] = []
