"""Sphinx configuration for the smartbeam documentation.

Build (offline, warnings are errors)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: gallery examples never open a window

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# Import the working tree's package even if it is not installed.
sys.path.insert(0, str(ROOT))

# -- Project information -----------------------------------------------------
project = "smartbeam"
author = "smartbeam developers"
copyright = "smartbeam developers"
try:
    release = metadata.version("smartbeam")
except metadata.PackageNotFoundError:  # running from a bare checkout
    release = "0.1.0"
version = ".".join(release.split(".")[:2])

# -- General configuration ---------------------------------------------------
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

exclude_patterns = ["_build", "examples", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints"]
templates_path = ["_templates"]
nitpicky = False
default_role = "literal"

# Equation numbers in the theory page: "(1)" placed at the right.
math_number_all = False
math_eqref_format = "({number})"

# -- autodoc / autosummary / numpydoc -----------------------------------------
autosummary_generate = True  # writes into docs/generated (gitignored)
autosummary_imported_members = True
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- sphinx-gallery ----------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "examples",  # docs/examples
    "gallery_dirs": "auto_examples",  # docs/auto_examples (gitignored)
    "filename_pattern": "/plot_",
    "ignore_pattern": r"__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "plot_gallery": "True",
    "reset_modules": ("matplotlib",),
    "first_notebook_cell": None,
    # No binder / jupyterlite: the site is self-contained and builds offline.
}

# -- HTML output -------------------------------------------------------------
try:
    import pydata_sphinx_theme  # noqa: F401

    html_theme = "pydata_sphinx_theme"
    html_theme_options = {
        "navigation_with_keys": False,
        "show_toc_level": 2,
        "navbar_align": "left",
        "footer_start": ["copyright"],
        "footer_end": ["sphinx-version"],
        "icon_links": [],
    }
    html_sidebars = {"index": [], "getting_started": []}
except ImportError:  # pragma: no cover - fallback theme
    html_theme = "alabaster"
    html_theme_options = {}

html_title = f"smartbeam {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_last_updated_fmt = None
