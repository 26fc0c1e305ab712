"""The README's Python examples run (the URDF of "your own robot" is the shipped IRB 120's)."""

from __future__ import annotations

import re
from pathlib import Path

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
