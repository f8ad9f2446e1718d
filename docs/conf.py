"""Sphinx configuration for the smartbeam documentation.

Build (offline, warnings are errors)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import shutil
import sys
from importlib import metadata
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: gallery examples never open a window

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# Import the working tree's package even if it is not installed.
sys.path.insert(0, str(ROOT))
# Local Sphinx helpers (the gallery's figure scraper, the API pages' checks).
sys.path.insert(0, str(HERE / "_ext"))

# docs/generated holds only what autosummary and smartbeam_api write at each build: clear
# it, so that a page of a name no longer listed (or of an old module path) cannot linger
# as a document outside every toctree.
shutil.rmtree(HERE / "generated", ignore_errors=True)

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
    # The API pages' bookkeeping (docs/_ext/smartbeam_api.py): every name of
    # smartbeam.__all__ and of each documented namespace's __all__ is listed on a page of
    # docs/api (a warning, so an error with -W, names what is missing); the flat-API
    # table of docs/api/index.rst; references to other paths of a documented object.
    "smartbeam_api",
]

exclude_patterns = ["_build", "_ext", "examples", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints"]
templates_path = ["_templates"]
# Every reference to a smartbeam object must resolve (docs/_ext/smartbeam_api.py maps the
# other paths of a documented object to its documented name): a broken one is an error
# with -W. References to other packages are not checked (no intersphinx: offline build).
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!smartbeam\.).*")]
# A private mixin in the "Bases:" line of the models and loops (how they pickle).
nitpick_ignore = [("py:class", "smartbeam._pickle.PicklesSystems")]
default_role = "literal"

# Equation numbers in the theory page: "(1)" placed at the right.
math_number_all = False
math_eqref_format = "({number})"

# -- autodoc / autosummary / numpydoc -----------------------------------------
autosummary_generate = True  # docs/api/*.rst write their pages into docs/generated (gitignored)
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
    # smartbeam's plot functions return figures that pyplot does not manage:
    # scrape those first (docs/_ext/sg_figure_scraper.py), then pyplot's.
    "image_scrapers": ("sg_figure_scraper.scrape_figures", "matplotlib"),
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


# -- Docstrings --------------------------------------------------------------
import re  # noqa: E402

_LITERAL = re.compile(r"(``.*?``|`[^`]*`)")
_PIPE = re.compile(r"(?<![\\|])\|(?!\|)")


def _escape_bars(app, what, name, obj, options, lines):
    """Escape ``|x|`` (absolute values in plain-text docstrings) outside literals.

    reST reads ``|name|`` as a substitution reference, so ``max |e| / |x|`` in
    a docstring is an error. Bars inside backticks, doctest blocks, literal
    blocks and math blocks are left alone.
    """
    in_block, block_indent = False, 0
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if in_block:
            if stripped and indent <= block_indent:
                in_block = False
            else:
                continue
        if stripped.startswith((">>>", "...")) or stripped.startswith(".. math::"):
            in_block = stripped.startswith(".. math::")
            block_indent = indent
            continue
        if "|" in line:
            parts = _LITERAL.split(line)
            lines[i] = "".join(p if k % 2 else _PIPE.sub(r"\\|", p) for k, p in enumerate(parts))
        if stripped.endswith("::"):
            in_block, block_indent = True, indent


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars, priority=400)
