"""Sphinx configuration of the semiactive documentation.

Build (warnings are errors; no network access is needed beyond installing the packages)::

    python -m pip install ".[docs]" && sphinx-build -W --keep-going -b html docs docs/_build/html

The build runs every example of ``examples/`` (sphinx-gallery), a short study whose numbers
feed "Reproducing the paper" (``_ext/study_tables.py``) and writes the API pages from
``__all__`` (``_ext/apipages.py``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import semiactive  # noqa: E402

project = "semiactive"
author = "semiactive developers"
copyright = "semiactive developers, BSD-3-Clause"  # noqa: A001
release = semiactive.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "apipages",
    "study_tables",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "**/.ipynb_checkpoints",
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.json",
    "auto_examples/*.md5",
    "_generated/*.md",  # included by pages, never pages of their own
]
# An empty glob (e.g. ``rig-*`` before the rig branch adds its page) must not fail the build.
suppress_warnings = ["toc.empty_glob"]

# -- MyST ------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# -- autodoc / numpydoc ------------------------------------------------------------------
autodoc_typehints = "none"  # numpydoc sections carry the types and units
autodoc_member_order = "bysource"
autodoc_default_options = {"exclude-members": "model_config, model_fields, model_computed_fields"}
numpydoc_show_class_members = False  # members come from autodoc's :members:
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# -- sphinx-gallery ------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every example runs (tests/test_docs.py checks the names)
    "ignore_pattern": r"(__init__|_common)\.py",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    "plot_gallery": "True",
    "write_computation_times": False,
}

# -- HTML --------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"semiactive {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_theme_options = {"navigation_with_keys": True}


class _EmptyGlobFilter:
    """Drop "toctree glob pattern ... didn't match any documents" (see ``suppress_warnings``).

    Sphinx 9.0 emits it without a warning type, so ``suppress_warnings`` cannot reach it;
    the globs ``guide/*`` and ``rig-*`` are meant for pages that other branches add.
    """

    def filter(self, record: object) -> bool:
        return "didn't match any documents" not in str(getattr(record, "msg", ""))


def setup(app: object) -> None:
    """Install the empty-glob filter on the logger of Sphinx's toctree directive."""
    import logging

    logging.getLogger("sphinx.sphinx.directives.other").addFilter(_EmptyGlobFilter())
