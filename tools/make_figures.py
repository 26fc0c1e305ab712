"""Make the README's figures and their captions: ``python tools/make_figures.py`` (``--check``:
only say whether they are current, exit 1 if not).

Each figure is drawn by the CLI's own plotting functions from a planned scenario. Its facts
(the command that draws it, the method, the evaluation counts, the catch) are computed once,
written into the PNG (its ``Description`` text) and into the README's caption, which sits
between ``<!-- figure:NAME -->`` and ``<!-- /figure -->`` markers. ``tests/test_readme.py``
plans the same scenarios and checks that both the files and the captions carry today's facts
(the numbers, not the pixels: the planner's counts move when the search changes, matplotlib's
pixels move with its version).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The README's figures: file, what is drawn, and a plain-words sentence on what it shows.
FIGURES = {
    "rear-center": {
        "file": "docs/rear-center.png",
        "kind": "arrival",
        "scenario": "rear-center",
        "alt": "rear-center: t_r for both swivel directions, t_o, the admissible region and the search",
        "about": ("the tool starts behind the robot, so the base can turn either way (two t_r curves, paper "
                  "Fig. 5d); the earliest admissible catch is the first point where t_r (the faster curve, pale "
                  "blue) falls below t_o"),
    },
    "front-center-hold": {
        "file": "docs/front-center-hold.png",
        "kind": "joints",
        "scenario": "front-center",
        "hold": 0.3,
        "alt": "front-center with a 0.3 s hold: q, qd and qdd of every joint during the catch, against the limits",
        "about": ("the executable motion of a velocity-matched catch: the approach ends moving with the belt, then "
                  "the tool follows the object for 0.3 s (green), every joint against its limits (dashed)"),
    },
}

DT = 0.004  # [s] the joint figure's sampling period (the CLI's default)


def command(name: str) -> str:
    """The CLI command that draws figure ``name`` (as the README quotes it)."""
    f = FIGURES[name]
    joints = " --joints" if f["kind"] == "joints" else ""
    hold = f" --hold {f['hold']:g}" if f.get("hold") else ""
    return f"intercept plot{joints} --scenario {f['scenario']}{hold} -o {f['file']}"


def _scenario(name: str):
    """The scenario of figure ``name``, with the command line's overrides (``--hold``)."""
    from intercept import Scenario

    f = FIGURES[name]
    sc = Scenario.preset(f["scenario"])
    return sc.replace(catch="velocity-matched", grasp_hold=f["hold"]) if f.get("hold") else sc


def facts(name: str) -> dict:
    """What figure ``name`` shows, computed afresh: the planner's answer and counts (the search
    method is the CLI's default, newton, as ``intercept plot`` uses)."""
    from intercept import plan

    f = FIGURES[name]
    sol = plan(_scenario(name))
    d = sol.details
    out = {"command": command(name), "method": sol.method, "mode": sol.mode.value, "swivel": sol.swivel,
           "branch": sol.branch, "s": round(sol.s, 4), "catch_time": round(sol.catch_time, 4)}
    if f["kind"] == "arrival":  # the picture shows every evaluation: their counts are its facts
        out.update(evaluations=sol.evaluations, table_evaluations=d.get("table_evaluations", 0))
        phases = d.get("iterate_phases") or []
        out["bracket_evaluations"] = sum(p == "bracket" for p in phases)
        out["search_evaluations"] = sum(p == "search" for p in phases)
    else:
        tr = sol.trajectory(DT)
        out.update(dt=DT, samples=len(tr), robot_arrival=round(sol.robot_arrival, 4))
    return out


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def caption(name: str, fx: dict) -> str:
    """The README's caption of figure ``name`` from its facts ``fx``."""
    f = FIGURES[name]
    head = f"*`{fx['command']}`: {f['about']}"
    if f["kind"] == "arrival":
        parts = [f"{fx['table_evaluations']} for the arrival table (grey ticks: its nodes, tabulated once and "
                 "shared by every later object on this belt)"]
        if fx["bracket_evaluations"]:
            parts.append(f"{fx['bracket_evaluations']} bracketing the crossing (grey squares)")
        parts.append(f"{fx['search_evaluations']} by the safeguarded Newton search inside the bracket the table gives "
                     "(olive band; red dots, numbered in evaluation order)")
        return (f"{head}. The catch: {fx['mode']} at s = {fx['s']:.4f} m, t = {fx['catch_time']:.4f} s, turning "
                f"{fx['swivel']}, configuration {fx['branch']}. {_plural(fx['evaluations'], 'evaluation')} of t_r: "
                + ", ".join(parts) + ".*")
    return (f"{head}: {fx['samples']} samples every {1e3 * fx['dt']:g} ms (the controller's grid, from t_now), "
            f"the catch at s = {fx['s']:.4f} m, t = {fx['catch_time']:.4f} s.*")


def block(name: str, fx: dict) -> str:
    """The README's lines of figure ``name``: the markers, the image, its caption."""
    f = FIGURES[name]
    return (f"<!-- figure:{name} -->\n![{f['alt']}]({f['file']})\n\n{caption(name, fx)}\n"
            "<!-- /figure -->")


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"<!-- figure:{re.escape(name)} -->\n.*?<!-- /figure -->", re.S)


def readme_block(text: str, name: str) -> str | None:
    """The README's current lines of figure ``name`` (None if its markers are missing)."""
    m = _pattern(name).search(text)
    return None if m is None else m.group(0)


def png_facts(path: Path) -> dict | None:
    """The facts stored in a figure file by :func:`draw` (None if it has none)."""
    from PIL import Image

    with Image.open(path) as im:
        text = im.info.get("Description")
    return None if text is None else json.loads(text)


def draw(name: str, fx: dict) -> Path:
    """Draw figure ``name`` to its file, its facts as the PNG's ``Description``."""
    from intercept.plotting import save_joint_plot, save_scenario_plot

    f = FIGURES[name]
    path = ROOT / f["file"]
    meta = {"Description": json.dumps(fx, sort_keys=True), "Software": "tools/make_figures.py"}
    sc = _scenario(name)
    if f["kind"] == "arrival":
        save_scenario_plot(sc, path, method=fx["method"], metadata=meta)
    else:
        save_joint_plot(sc, path, dt=fx["dt"], metadata=meta)
    return path


def stale(root: Path = ROOT) -> list[str]:
    """Why the figures or captions are not current (empty: they are)."""
    text = (root / "README.md").read_text()
    out = []
    for name, f in FIGURES.items():
        fx = facts(name)
        path = root / f["file"]
        if not path.exists() or png_facts(path) != fx:
            out.append(f"{f['file']} does not show today's facts {fx}")
        if readme_block(text, name) != block(name, fx):
            out.append(f"README.md's caption of {name} is not current")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="only check; exit 1 if a figure or caption is stale")
    args = p.parse_args(argv)
    if args.check:
        why = stale()
        for line in why:
            print(line, file=sys.stderr)
        return 1 if why else 0
    readme = ROOT / "README.md"
    text = readme.read_text()
    for name in FIGURES:
        fx = facts(name)
        print(f"wrote {draw(name, fx).relative_to(ROOT)}")
        if readme_block(text, name) is None:
            print(f"README.md has no <!-- figure:{name} --> block: add one where the figure belongs", file=sys.stderr)
            return 1
        text = _pattern(name).sub(lambda _m: block(name, fx), text)
    readme.write_text(text)
    print("README.md captions updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
