"""The closed-form velocity-matched planner gives the catches the Ruckig-per-target planner gave.

tests/data/velocity_matched_answers.json holds the answers of the implementation that called
Ruckig for every candidate target and walked the hold by predictor-corrector (commit caa8707), on
the presets and irb120-belt, hold 0 and 0.2 s, four objects each. The closed form (Ruckig's own
profiles, computed), the hold limits along the IK curves and the two-stage hold search must give
the same status and catch time within 1e-6 s (the closed form equals Ruckig to 1e-9 s).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from intercept import Scenario, plan
from intercept.models import ConveyedObject

ROOT = Path(__file__).resolve().parent.parent
DATA = json.loads((Path(__file__).parent / "data" / "velocity_matched_answers.json").read_text())["answers"]
NAMES = ["front-begin", "front-center", "front-end", "rear-center", "rear-center-cw", "rear-center-ccw",
         "rear-center-any-branch", "too-fast"]


def _cases():
    scs = [(n, lambda n=n: Scenario.preset(n)) for n in NAMES]
    scs.append(("irb120", lambda: Scenario.from_file(ROOT / "examples" / "irb120-belt.json")))
    return scs


@pytest.mark.parametrize("name, load", _cases(), ids=[c[0] for c in _cases()])
def test_velocity_matched_catches_are_unchanged(name, load):
    rng = np.random.default_rng(5)
    base = load()
    # the same draws, in the same order, as the recording (rng shared by every case in turn)
    skip = [n for n, _ in _cases()].index(name) * 2 * 3 * 2
    rng.uniform(size=skip)
    for hold in (0.0, 0.2):
        for k in range(4):
            sc = base.replace(catch="velocity-matched", grasp_hold=hold)
            if k:
                sc = sc.replace(obj=ConveyedObject(base.obj.s_detect + float(rng.uniform(-0.2, 0.2)),
                                                   base.obj.t_detect + float(rng.uniform(0, 0.3))))
            want = DATA[f"{name}|velocity-matched|{hold}|{k}"]
            sol = plan(sc)
            assert sol.status.value == want[0], (name, hold, k)
            if want[1] is not None:
                assert sol.catch_time == pytest.approx(want[1], abs=1e-6), (name, hold, k)
                assert sol.s == pytest.approx(want[2], abs=1e-5), (name, hold, k)
