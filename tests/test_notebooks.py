"""The notebooks run from top to bottom in a fresh kernel, so they cannot rot.

Their cells assert the numbers their text quotes (the printed certificate's largest eigenvalue,
the observer poles, the steady-state errors, ...), so a run without error is a real check. The
documentation build executes every notebook (myst-nb, a cell that raises fails it), so when the
docs extra is installed these tests read the notebooks as that build executed them (the session
fixture ``docs_build`` of ``conftest.py``) instead of running them a second time. Without it,
each notebook runs here, in a temporary working directory, with matplotlib's Agg backend and
single-threaded BLAS (as in ``conftest.py``).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import DOCS_MISSING

# One worker builds the docs once for every test that reads them (pytest-xdist).
pytestmark = pytest.mark.xdist_group("docs")

nbformat = pytest.importorskip("nbformat", reason="the notebook tests need nbformat")
nbclient = pytest.importorskip("nbclient", reason="the notebook tests need nbclient")
pytest.importorskip("ipykernel", reason="the notebook tests need ipykernel (kernel python3)")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
TIMEOUT = 180  # seconds per cell; each notebook takes well under a minute


def _run(name: str, request: pytest.FixtureRequest):
    """The notebook `name` executed: by the documentation build when it runs, else here."""
    if not DOCS_MISSING:
        build = request.getfixturevalue("docs_build")
        assert build.returncode == 0, f"the docs build failed:\n{build.stderr[-3000:]}"
        return nbformat.read(build.executed / name, as_version=4)
    tmp_path = request.getfixturevalue("tmp_path")
    monkeypatch = request.getfixturevalue("monkeypatch")
    # The kernel inherits this process's environment.
    monkeypatch.setenv("MPLBACKEND", "Agg")
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    return notebook


def _text(notebook) -> str:
    """All stream and plain-text output of the executed notebook."""
    parts = []
    for cell in notebook.cells:
        for output in cell.get("outputs", []):
            if output.get("output_type") == "stream":
                parts.append(output.get("text", ""))
            elif "data" in output:
                parts.append(output["data"].get("text/plain", ""))
    return "\n".join(parts)


@pytest.mark.parametrize(
    "name",
    [
        "01-paper-reproduction.ipynb",
        "02-tour.ipynb",
        "03-delay-dependent.ipynb",
        "04-composite-hinf.ipynb",
    ],
)
def test_saved_without_outputs(name):
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    nbformat.validate(notebook)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code
    assert all(not cell.outputs and cell.execution_count is None for cell in code)


def test_paper_reproduction_notebook(request):
    notebook = _run("01-paper-reproduction.ipynb", request)
    text = _text(notebook)
    assert "Certificate violates LMI (14): largest eigenvalue +4.94" in text
    assert "violated diagonal blocks: Lambda22" in text
    assert "E1 and E2 must have the same number of rows" in text


def test_tour_notebook(request):
    notebook = _run("02-tour.ipynb", request)
    text = _text(notebook)
    assert "16 of 16 traces reached the end" in text
    assert "delay margin: inf" in text


def test_delay_dependent_notebook(request):
    notebook = _run("03-delay-dependent.ipynb", request)
    text = _text(notebook)
    assert "Theorem 1 refused: LMI (14) is infeasible" in text
    assert "stable constant delays in [0, 1]: [(0.0, 1.0)]" in text
    assert "tau_max margin of (S11)" in text


def test_composite_hinf_notebook(request):
    notebook = _run("04-composite-hinf.ipynb", request)
    text = _text(notebook)
    assert "composite: certified gamma = " in text
    assert "H-infinity state feedback" in text
    figures = [
        output
        for cell in notebook.cells
        for output in cell.get("outputs", [])
        if "image/png" in output.get("data", {})
    ]
    assert figures, "the notebook drew no figure"
