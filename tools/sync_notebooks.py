"""Build notebooks/*.ipynb from their Jupytext sources notebooks/*.py (percent format).

Run:  python tools/sync_notebooks.py        (after editing a notebooks/*.py source)

The .py files are the sources (diffable, reviewed); each .ipynb is written from its source with no
outputs and deterministic cell ids, for opening in Jupyter without Jupytext. The test suite checks
that every .ipynb matches its source and runs the sources.
"""

from __future__ import annotations

import sys
from pathlib import Path

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def build(source: Path):
    """The notebook of a Jupytext source: outputs stripped, cell ids ``cell-00``, ``cell-01``, ..."""
    import jupytext
    import nbformat

    nb = jupytext.read(source)
    nb.metadata.pop("jupytext", None)
    nb.metadata.setdefault("kernelspec", {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"})
    nb.metadata["language_info"] = {"name": "python"}
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:02d}"
        cell.metadata = {}
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    nb.nbformat, nb.nbformat_minor = 4, 5
    nbformat.validate(nb)
    return nb


def main(argv=None) -> int:
    import nbformat

    for source in sorted(NOTEBOOKS.glob("*.py")):
        target = source.with_suffix(".ipynb")
        nbformat.write(build(source), target)
        print(f"wrote {target.relative_to(NOTEBOOKS.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
