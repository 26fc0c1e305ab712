"""The README's Python examples run (the URDF of "your own robot" is the shipped IRB 120's), and its
figures and captions are current (tools/make_figures.py)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _blocks():
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_python_examples_run(capsys):
    blocks = _blocks()
    assert len(blocks) >= 2
    urdf = str(ROOT / "models" / "robots" / "irb120.urdf")
    for code in blocks:
        exec(compile(code.replace('"my_arm.urdf"', repr(urdf)), "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "intercept optimal" in out
    assert "'status': 'intercept'" in out and "'mode': 'optimal'" in out


def _make_figures():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_figures", ROOT / "tools" / "make_figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_readme_figures_are_current():
    """Each figure of the README is made by tools/make_figures.py: its file and its caption carry
    the facts (evaluation counts, the catch) of a plan made now; a change of the search that moves
    them makes this fail until `python tools/make_figures.py` is run again."""
    pytest.importorskip("PIL")
    mf = _make_figures()
    text = (ROOT / "README.md").read_text()
    for name, f in mf.FIGURES.items():
        fx = mf.facts(name)
        assert fx["command"] in text and f["file"] in text
        assert mf.png_facts(ROOT / f["file"]) == fx, f"{f['file']} is stale: python tools/make_figures.py"
        assert mf.readme_block(text, name) == mf.block(name, fx), f"the caption of {name} is stale: python tools/make_figures.py"
    rc = mf.facts("rear-center")  # the caption's numbers are the planner's own
    from intercept import Scenario, plan

    sol = plan(Scenario.preset("rear-center"))
    assert rc["evaluations"] == sol.evaluations and rc["method"] == "newton" == sol.method
    assert f"{sol.evaluations} evaluations of t_r" in mf.readme_block(text, "rear-center")
    figures = {p.name for p in (ROOT / "docs").glob("*.png")}
    assert figures == {Path(f["file"]).name for f in mf.FIGURES.values()}, "a figure in docs/ no script makes"
