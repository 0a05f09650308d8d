"""Sphinx configuration of hydroservo's documentation.

Build from the repository's root (every gallery script runs; warnings are errors):

    python3 -m pip install -e ".[docs]"
    python3 -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
# Document the source tree beside these pages (a clone's own code, even where another
# checkout is installed), and find this folder's extensions.
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(DOCS / "_ext"))

import hydroservo  # noqa: E402

project = "hydroservo"
author = "hydroservo's authors"
copyright = "hydroservo's authors, MIT licence"
release = hydroservo.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "hydroservo_docs",  # docs/_ext: the measured-figures table
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "**.ipynb_checkpoints"]
templates_path = ["_templates"]

# --- Markdown (MyST) ----------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3  # [text](page.md#a-section) links to sections

# --- the API reference --------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {
    "members": True,
    "member-order": "bysource",
    # pydantic's own machinery on the models (Design, Machine, ...)
    "exclude-members": "model_config, model_fields, model_computed_fields",
}
autodoc_typehints = "none"  # numpydoc's Parameters and Returns say the types
add_module_names = False
numpydoc_show_class_members = False  # the class template lists the members itself
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = False

# numpydoc's validation of the public API (hydroservo/__init__.py's _EXPORTS and their
# members): every docstring says what the object is for, documents each parameter with a
# description, and says what a function returns. A finding is a warning, so the build
# (-W) fails on it.
numpydoc_validation_checks = {
    "GL08",  # the object has no docstring
    "SS01",  # no summary
    "PR01",  # a parameter not documented
    "PR02",  # a documented parameter that does not exist
    "PR07",  # a parameter without a description
    "RT01",  # no Returns section
}
_PUBLIC = "|".join(sorted(hydroservo._EXPORTS, key=len, reverse=True))
numpydoc_validation_exclude = {
    # only the public API is held to the checks (the layer modules' pages are documented
    # as they are)
    rf"^hydroservo\.(?!(?:{_PUBLIC})(?:\.|$))",
    # a type alias has no docstring of its own: its ``#:`` comment is shown
    r"^hydroservo\.ProgressCallback$",
}
# A class documents its fields under Parameters or, for a result the library builds,
# under Attributes (tests/test_docs.py checks that every field is there).
numpydoc_validation_overrides = {"PR01": [r"(?m)^\s*Attributes\s*\n\s*-{3,}\s*$"]}

# --- the gallery --------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every plot_*.py runs at each build
    "ignore_pattern": r"__init__\.py",
    "image_scrapers": ("matplotlib", "hydroservo_docs.scrape_drawn"),
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "min_reported_time": 1,
}

# --- HTML ---------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"hydroservo {release}"
html_static_path: list[str] = []
html_theme_options = {
    "navigation_with_keys": False,
    "header_links_before_dropdown": 6,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version", "theme-version"],
}
# pages without a section of their own need no section navigation
html_sidebars = {"index": [], "getting-started": [], "model": []}
html_show_sourcelink = False
html_context = {"default_mode": "light"}
