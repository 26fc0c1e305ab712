"""Build the API reference from the docstrings with pdoc (``pip install pdoc``).

Run:  python tools/build_docs.py [OUTPUT_DIR]     (default docs/api; not committed)

Every module of the installed ``intercept`` namespace (``intercept``, ``intercept.models``,
``intercept.search``, ``intercept.optim`` and their submodules) gets a page. The test suite runs
this into a temporary folder, so the reference cannot rot.
"""

from __future__ import annotations

import pkgutil
import sys
from pathlib import Path


def modules() -> list[str]:
    import importlib

    names = []
    for pkg_name in ("intercept", "intercept.models", "intercept.search", "intercept.optim", "intercept.plotting"):
        pkg = importlib.import_module(pkg_name)
        names.append(pkg_name)
        # one level each (the packages are flat); iter_modules, not walk_packages: the
        # editable install's path mapping makes a recursive walk loop
        for info in pkgutil.iter_modules(pkg.__path__):
            if not info.ispkg and info.name != "__main__":
                names.append(f"{pkg_name}.{info.name}")
    return sorted(set(names))


def build(out: Path) -> list[Path]:
    import warnings

    import pdoc

    mods = modules()
    with warnings.catch_warnings():
        # intercept.search re-exports functions named like their modules (bisection, newton):
        # pdoc notes the second spec of the same module; one page is written, as wanted
        warnings.filterwarnings("ignore", message="The module specification", category=UserWarning)
        pdoc.pdoc(*mods, output_directory=Path(out))
    return sorted(Path(out).rglob("*.html"))


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "docs" / "api"
    pages = build(out)
    print(f"wrote {len(pages)} pages to {out}")
