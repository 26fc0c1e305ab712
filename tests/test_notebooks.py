"""Every notebook in notebooks/ runs top to bottom, and is committed without outputs."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))
CELL_TIMEOUT = 300  # s
BUDGET = 120.0  # s per notebook, kernel start included


def test_the_notebooks_are_there():
    names = {p.name for p in PATHS}
    assert {"arrival-time-curves.ipynb", "search-convergence.ipynb"} <= names


def test_kernel_is_this_interpreter():
    """The "python3" kernel must run the interpreter (venv) that runs the tests."""
    from jupyter_client.kernelspec import KernelSpecManager

    argv0 = KernelSpecManager().get_kernel_spec("python3").argv[0]
    # jupyter_client replaces a bare "python"/"python3" by sys.executable when it launches.
    assert argv0 in {"python", f"python{sys.version_info[0]}", sys.executable}, argv0


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name} cell {i} has outputs: clear them before committing"
            assert cell.execution_count is None, f"{path.name} cell {i} has an execution count"


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_notebook_runs(path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, kernel_name="python3", timeout=CELL_TIMEOUT, resources={"metadata": {"path": str(NOTEBOOKS)}})
    start = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name} failed:\n{exc}", pytrace=False)
    elapsed = time.perf_counter() - start
    print(f"{path.name}: {elapsed:.1f} s")
    assert elapsed < BUDGET, f"{path.name} took {elapsed:.0f} s (budget {BUDGET:.0f} s)"


SOURCES = sorted(NOTEBOOKS.glob("*.py"))


def test_every_notebook_has_its_jupytext_source_and_matches_it():
    """The .py files (Jupytext percent format) are the sources; each .ipynb is built from its
    source by tools/sync_notebooks.py and must not drift from it."""
    jupytext = pytest.importorskip("jupytext")
    import importlib.util

    spec = importlib.util.spec_from_file_location("sync_notebooks", NOTEBOOKS.parent / "tools" / "sync_notebooks.py")
    sync = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sync)
    assert {p.stem for p in SOURCES} == {p.stem for p in PATHS}
    for source in SOURCES:
        built = sync.build(source)
        committed = nbformat.read(source.with_suffix(".ipynb"), as_version=4)
        assert [(c.cell_type, c.source) for c in built.cells] == [(c.cell_type, c.source) for c in committed.cells], (
            f"{source.name} and its .ipynb differ: run python tools/sync_notebooks.py")
    del jupytext
