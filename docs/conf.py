"""Sphinx configuration of the dobc_control documentation.

Build with ``sphinx-build -W -b html docs docs/_build/html``. Everything works offline: no
intersphinx, MathJax is bundled into the build (``sphinx-mathjax-offline``), the gallery examples
are small enough to run on every build, and the notebooks of ``notebooks/`` are executed once by
the build (myst-nb) and rendered with their outputs.

Generated into ``docs/`` by a build (all ignored by git): ``auto_examples/`` (the gallery),
``generated/`` (one page per public object, autosummary) and ``notebooks/`` (copies of
``../notebooks/*.ipynb``, which Sphinx needs inside its source folder).
"""

import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# No MPLBACKEND: the notebooks' kernels then draw their figures inline (ipykernel's default;
# an inherited MPLBACKEND=Agg would leave the rendered notebooks without figures), and the
# gallery's scraper selects Agg itself.
os.environ.pop("MPLBACKEND", None)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import dobc_control

sys.path.insert(0, str(HERE / "_ext"))

project = "dobc_control"
author = "dobc_control developers"
copyright = "2026, dobc_control developers"
version = release = dobc_control.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 copied into _static/mathjax: maths renders offline
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "sphinx_copybutton",
    "myst_nb",  # the notebooks and CHANGELOG.md (myst-nb brings myst-parser)
    "cli_help",  # docs/_ext/cli_help.py: the command's --help, generated at build time
    "viewcode_backlinks",  # docs/_ext: [docs] links of internals land on their entries
]

exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb"]
templates_path = ["_templates"]
nitpicky = False
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# -- autodoc and numpydoc ----------------------------------------------------------------------
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"
autodoc_inherit_docstrings = False
numpydoc_show_class_members = False
numpydoc_show_inherited_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

autosummary_generate = True
autosummary_imported_members = False

# -- the notebooks (myst-nb) -------------------------------------------------------------------
# Executed once per build, each in a temporary folder (so nothing is written into the source
# tree); a cell that raises fails the build. tests/test_notebooks.py reads the executed copies
# that myst-nb leaves in <build>/jupyter_execute/notebooks/ instead of running them again.
NOTEBOOKS = HERE.parent / "notebooks"
nb_execution_mode = "force"
nb_execution_in_temp = True
nb_execution_raise_on_error = True
nb_execution_timeout = 180
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3


def _copy_notebooks() -> None:
    """Copy ``../notebooks/*.ipynb`` into ``docs/notebooks/`` (only those that changed)."""
    target = HERE / "notebooks"
    target.mkdir(exist_ok=True)
    for source in sorted(NOTEBOOKS.glob("*.ipynb")):
        copy = target / source.name
        if not copy.is_file() or copy.read_bytes() != source.read_bytes():
            shutil.copyfile(source, copy)


_copy_notebooks()

# -- copy button: the prompts are not copied -----------------------------------------------------
copybutton_prompt_text = r">>> |\.\.\. |\$ "
copybutton_prompt_is_regexp = True

# -- sphinx-gallery ----------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples" / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": "/plot_",
    "image_scrapers": ("matplotlib",),
    "backreferences_dir": None,
    "download_all_examples": False,
    "remove_config_comments": True,
    "min_reported_time": 1,
    "capture_repr": (),
    "abort_on_example_error": True,
    "show_memory": False,
    "write_computation_times": False,
}

# -- HTML --------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"dobc_control {release}"
html_static_path = ["_static"]
html_css_files = ["dobc.css"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 6,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_sidebars = {"**": ["sidebar-nav-bs"]}
html_show_sourcelink = False
