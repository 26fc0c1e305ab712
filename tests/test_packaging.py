"""One import namespace: `intercept`; no bare top-level `models`, `search`, `optim`."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", ["models", "search", "optim"])
def test_bare_top_level_modules_are_not_installed(tmp_path, name):
    r = subprocess.run([sys.executable, "-c", f"import {name}"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode != 0 and "ModuleNotFoundError" in r.stderr


def test_subpackages_import_from_anywhere(tmp_path):
    code = "import intercept, intercept.models, intercept.search, intercept.optim, sys; print(intercept.__version__); print('casadi' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    version, casadi_loaded = r.stdout.split()
    assert version == "0.1.0"
    assert casadi_loaded == "False", "casadi must not be imported at package import time"


def test_search_imports_nothing_from_models():
    for path in (ROOT / "search").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                assert "models" not in mod and not mod.startswith(("pinocchio", "ruckig", "casadi")), (path, mod)
            elif isinstance(node, ast.Import):
                for a in node.names:
                    assert not a.name.startswith(("intercept.models", "pinocchio", "ruckig", "casadi")), (path, a.name)


def test_wheel_holds_only_the_intercept_namespace(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(tmp_path), str(ROOT)],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    import zipfile

    (wheel,) = tmp_path.glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert tops == {"intercept"}
    for needed in ("intercept/models/robots/ur5.urdf", "intercept/models/scenarios/front-center.json", "intercept/py.typed", "intercept/search/bracket.py"):
        assert needed in names


def test_source_checkout_maps_the_subpackages():
    """Started in the repository root, `import intercept` finds models/ search/ optim/ as sub-packages."""
    r = subprocess.run([sys.executable, "-c", "import intercept.models, intercept.search, intercept.optim; print(intercept.models.__file__)"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-c", "import models"], cwd=ROOT / "tests", capture_output=True, text=True)
    assert r.returncode != 0
