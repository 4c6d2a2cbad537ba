"""The documentation builds with warnings as errors, gallery included.

The sources (``docs/`` and ``examples/``) are copied to a temporary directory first, so that the
build (sphinx-gallery writes ``auto_examples/`` next to ``conf.py``) leaves the checkout alone.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

for _module in ("sphinx", "numpydoc", "sphinx_gallery", "pydata_sphinx_theme"):
    pytest.importorskip(_module, reason=f"building the docs needs {_module} (the docs extra)")

ROOT = Path(__file__).resolve().parent.parent
IGNORE = shutil.ignore_patterns("_build", "auto_examples", "__pycache__", "*.pyc")


def test_docs_build_without_warnings(tmp_path):
    source = tmp_path / "src"
    shutil.copytree(ROOT / "docs", source / "docs", ignore=IGNORE)
    shutil.copytree(ROOT / "examples", source / "examples", ignore=IGNORE)
    out = tmp_path / "html"
    env = dict(os.environ, MPLBACKEND="Agg")
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html"]
    result = subprocess.run(
        [*command, str(source / "docs"), str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 0, f"sphinx-build -W failed:\n{result.stderr[-5000:]}"
    assert "WARNING" not in result.stderr, result.stderr[-5000:]
    for page in ("index", "getting_started", "theory", "findings", "api", "cli"):
        assert (out / f"{page}.html").is_file(), page
    gallery = out / "auto_examples"
    examples = sorted(p.stem for p in gallery.glob("plot_*.html"))
    assert len(examples) >= 3, examples
    assert list((out / "_images").glob("sphx_glr_plot_*.png")), "the gallery produced no figures"
    findings = (out / "findings.html").read_text()
    assert "+4.948" in findings and "Lambda22" in findings
    api = (out / "api.html").read_text()
    for name in ("dobc_design", "simulate", "monte_carlo", "robust_state_feedback"):
        assert f'id="dobc_control.{name}"' in api, name
