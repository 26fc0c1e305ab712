"""The API reference builds from the docstrings (pdoc), every module of the namespace gets a page,
and the public entry points are documented there."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _tool():
    spec = importlib.util.spec_from_file_location("build_docs", ROOT / "tools" / "build_docs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_api_reference_builds(tmp_path):
    pytest.importorskip("pdoc")
    tool = _tool()
    pages = {p.relative_to(tmp_path).as_posix() for p in tool.build(tmp_path)}
    for mod in tool.modules():
        assert mod.replace(".", "/") + ".html" in pages, mod
    plan = (tmp_path / "intercept" / "planner.html").read_text()
    assert "Earliest catch of the scenario" in plan and "newton" in plan
    assert "solve_rendezvous" in (tmp_path / "intercept" / "optim" / "solve.html").read_text()
    assert "verify_scenario" in (tmp_path / "intercept" / "verify.html").read_text()
