"""Recompute the expected answers of the reproduction files in ``repro/`` with the independent
reference of ``tests/reference.py`` (its own IK, representatives, turning rule and timing laws;
no code of ``models/``), and write them to ``repro/expected.json``.

    python tests/data/make_repro.py          # from the checkout, the project installed

For each file: the earliest catch (a scan of 4001 points over the searched window, the first
admissible cell bisected to 1e-10 m), its catch time and t_r there; for d5 also the island on
which the robot can catch at all (where t_r is finite, its ends bisected). The tests quote these
numbers (test_branches.py, test_nlp_defects.py, the table of ``repro/README.md``);
``test_reference.py::test_the_repro_numbers_are_the_references`` checks that the quoted numbers
are these and that they still hold under the reference.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from reference import Reference, earliest_catch  # noqa: E402

REPRO = HERE / "repro"
#: file -> the scenario's branch rule to use (None: the file's own)
CASES = {
    "d1-reach-edge": None,
    "d2-nlp-bounds-near-limit": "start",
    "d3-nlp-joint-limit-edge": None,
    "d4-nlp-robot-arrival": None,
    "d4b-nlp-other-branch-robot-arrival": None,
    "d5-sub-node-island": None,
}


def _reference(name: str, branch) -> Reference:
    d = json.loads((REPRO / f"{name}.json").read_text())
    if branch is not None:
        d["branch"] = branch
    return Reference.from_dict(d, base_dir=REPRO)


def _finite_stretch(ref: Reference, lo: float, hi: float, n: int = 4001, xtol: float = 1e-10):
    """Where t_r is finite on [lo, hi]: its first stretch's ends, bisected."""
    import numpy as np

    xs = np.linspace(lo, hi, n)
    ref.scan(xs)
    fin = [math.isfinite(ref.time(float(x))) for x in xs]
    i = fin.index(True)
    j = i
    while j + 1 < n and fin[j + 1]:
        j += 1

    def edge(a, b):  # a finite, b not
        while abs(b - a) > xtol:
            m = 0.5 * (a + b)
            if math.isfinite(ref.time(m)):
                a = m
            else:
                b = m
        return a

    left = float(xs[0]) if i == 0 else edge(float(xs[i]), float(xs[i - 1]))
    right = float(xs[-1]) if j == n - 1 else edge(float(xs[j]), float(xs[j + 1]))
    return left, right


def compute() -> dict:
    out = {}
    for name, branch in CASES.items():
        ref = _reference(name, branch)
        s, T, t_r = earliest_catch(ref, n=4001)
        row = {"s": s, "catch_time": T, "robot_arrival": t_r, "branch": branch or ref.branch}
        if name == "d5-sub-node-island":
            row["island"] = list(_finite_stretch(ref, s - 0.01, s + 0.01))
        out[name] = row
        print(f"{name:40s} s = {s:.6f} m, catch {T:.6f} s, t_r {t_r:.6f} s" + (
            f", island [{row['island'][0]:.6f}, {row['island'][1]:.6f}]" if "island" in row else ""))
    return out


if __name__ == "__main__":
    (REPRO / "expected.json").write_text(json.dumps(compute(), indent=2) + "\n")
