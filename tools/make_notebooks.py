"""Write notebooks/*.ipynb (outputs stripped, deterministic cell ids) from the cell texts below."""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "notebooks"


def notebook(cells):
    nb = new_notebook()
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    out = []
    for i, (kind, text) in enumerate(cells):
        cell = new_markdown_cell(text.strip("\n")) if kind == "md" else new_code_cell(text.strip("\n"))
        cell.id = f"cell-{i:02d}"
        out.append(cell)
    nb.cells = out
    nbformat.validate(nb)
    return nb


def md(text):
    return ("md", text)


def code(text):
    return ("code", text)


# ============================================================================ arrival-time-curves

ARRIVAL = [
    md(r"""
# Robot and object arrival time curves: the five cases of the paper's Fig. 5

Shin et al. (CIRA 2007) sort the start poses of the robot relative to the belt into four
positions (their Fig. 4: front beginning, front centre, front end, rear centre) and show the
shape of the robot arrival time $t_r(x)$ that each one gives against the object arrival time
$t_o(x) = c_1 x + c_2$ (their Fig. 5 (a)-(e)). The catch is admissible where
$t_r(x) \le t_o(x)$; the earliest catch is the first intersection of the two curves.

This notebook reproduces the five cases with the shipped UR5 presets (`intercept scenarios`
lists them). In the curve panels $t_o$ is the solid black line and $t_r$ dashed (the paper
draws $t_r$ dotted), the admissible region is green and the planned catch is the star. The
panels above them show each start pose from above: the belt with its tracking window (green),
the robot base, the arm's joint chain at $q_0$ projected on the xy plane, the tool (red cross)
and the object (brown diamond) when the robot starts.
"""),
    code(r"""
import re

import numpy as np
import matplotlib.pyplot as plt

from intercept import Scenario, plan
from intercept.plotting import arrival_curves, plot_arrival_curves, plot_top_view

CASES = {
    "front-begin": "(a) t_r increasing",
    "front-center": "(b) t_r parabolic",
    "front-end": "(c) t_r decreasing",
    "rear-center": "(d) two swivel curves",
    "too-fast": "(e) no solution",
}
scenarios = {name: Scenario.preset(name) for name in CASES}
solutions = {name: plan(sc) for name, sc in scenarios.items()}
curves = {name: arrival_curves(sc, samples=400) for name, sc in scenarios.items()}

for name, sol in solutions.items():
    sc = scenarios[name]
    result = (f"catch at s = {sol.s:+.4f} m, t = {sol.catch_time:.4f} s ({sol.mode.value}, swivel {sol.swivel})"
              if sol.found else "no solution")
    print(f"{name:13s} belt {sc.conveyor.speed:.1f} m/s, window {sc.conveyor.s_min:+.1f}..{sc.conveyor.s_max:+.1f} m: {result}")
"""),
    code(r"""
def shared_legend(fig, axes, **kw):
    # One legend for several panels; labels that differ only in their details (after ", " or
    # " [": reachable ranges, off-scale notes, window bounds) are merged.
    seen = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(re.split(r", | \[", lab)[0], h)
    fig.legend(list(seen.values()), list(seen), fontsize=9, frameon=False, **kw)


fig, axes = plt.subplots(2, 5, figsize=(22, 9.5), gridspec_kw=dict(height_ratios=[1, 1.15]))
fig.subplots_adjust(left=0.04, right=0.99, top=0.91, bottom=0.13, wspace=0.3, hspace=0.42)
for k, (name, label) in enumerate(CASES.items()):
    sc, sol = scenarios[name], solutions[name]
    plot_top_view(sc, ax=axes[0, k], legend=False)
    axes[0, k].set_title(f"{name}: start pose")
    plot_arrival_curves(sc, sol, ax=axes[1, k], curves=curves[name])
    axes[1, k].set_title(f"Fig. 5{label}")
shared_legend(fig, axes[0], loc="upper center", ncol=6, bbox_to_anchor=(0.5, 1.0))
shared_legend(fig, axes[1], loc="lower center", ncol=8, bbox_to_anchor=(0.5, 0.0))
plt.show()
"""),
    md(r"""
Each case in turn, larger, with a check that the curve has the shape the paper describes
(the checks fail the notebook, and so the test suite, if a model change breaks a case).
"""),
    code(r"""
def show(name, extra=None):
    # Start pose and catch pose from above, next to the arrival time curves.
    sc, sol = scenarios[name], solutions[name]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(14, 5.6), gridspec_kw=dict(width_ratios=[1, 1.7]))
    fig.subplots_adjust(left=0.05, right=0.78, bottom=0.27, top=0.88, wspace=0.25)
    plot_top_view(sc, ax=ax0, solution=sol, legend=False)
    ax0.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=8, frameon=False)
    ax0.set_title(f"{name}: start pose (dark), catch pose (pale)", fontsize=10)
    plot_arrival_curves(sc, sol, ax=ax1, curves=curves[name])
    ax1.set_title(f"Fig. 5{CASES[name]}\n{sc.description}", fontsize=10)
    if extra is not None:
        extra(ax1)
    ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    plt.show()


def searched(name):
    # The sampled curves restricted to the searched window of the plan.
    c, (lo, hi) = curves[name], solutions[name].window
    inside = (c.s >= lo) & (c.s <= hi)
    return c.s[inside], c.t_r[inside], c.t_o[inside]
"""),
    md(r"""
## (a) Front beginning: $t_r$ increasing

The tool starts above the beginning of the tracking window (Fig. 4(a)). Every point further
down the belt is further from the tool, so $t_r$ increases along the belt, as does $t_o$: the
curves cross once and the robot catches the object where they meet. In this preset the robot
only starts at $t_{now} = 1$ s, when the object has already passed $s = -0.3$ m, so the search
starts there: the start of the window is greyed out in the search plots.
"""),
    code(r"""
s, t_r, t_o = searched("front-begin")
assert np.all(np.diff(t_r) >= -1e-9), "t_r increases over the searched window"
assert solutions["front-begin"].mode.value == "optimal"
show("front-begin")
"""),
    md(r"""
## (b) Front centre: $t_r$ parabolic

The tool starts above the middle of the window (Fig. 4(b)): $t_r$ is smallest under the tool
and grows towards both ends, a valley (Fig. 5(b)). $t_o$ can cross it twice, on the way down
and on the way up; the first crossing is the catch. As the paper argues, the search can keep
to the left branch: right of the valley the robot could wait under its start pose instead.
Here the second crossing would lie beyond the end of the window.
"""),
    code(r"""
s, t_r, t_o = searched("front-center")
i = int(np.argmin(t_r))
assert 0 < i < len(t_r) - 1, "the valley of t_r lies inside the window"
assert np.all(np.diff(t_r[: i + 1]) <= 1e-9) and np.all(np.diff(t_r[i:]) >= -1e-9), "t_r falls, then rises"
print(f"valley of t_r at s = {s[i]:+.4f} m, t_r = {t_r[i]:.4f} s")
show("front-center")
"""),
    md(r"""
## (c) Front end: $t_r$ decreasing

The tool starts above the end of the window (Fig. 4(c)): the further down the belt, the closer
to the tool, so $t_r$ decreases (Fig. 5(c)) while $t_o$ increases: one crossing, the catch.
"""),
    code(r"""
s, t_r, t_o = searched("front-end")
assert np.all(np.diff(t_r) <= 1e-9), "t_r decreases over the searched window"
show("front-end")
"""),
    md(r"""
## (d) Rear centre: two swivel curves

The tool starts behind the robot (Fig. 4(d)). The base (swivel) joint can turn either way to
bring the tool over the belt, and each direction gives its own curve: turning clockwise, $t_r$
increases along the belt; turning counter-clockwise, it decreases (Fig. 5(d)). Each crosses
$t_o$ once, at $x^*$ and $x^{**}$; the paper takes the one with the smaller $x$. With
`swivel: any` the planner searches the faster of the two directions at every point (the pale
band), whose first crossing is that smaller one. The presets `rear-center-cw` and
`rear-center-ccw` force one direction, as a manufacturer's cable-winding limit on the swivel
axis would: then only one curve is available. Here the counter-clockwise turn cannot reach the
start of the window within the joint limits (a gap in its curve).
"""),
    code(r"""
cw, ccw = plan(Scenario.preset("rear-center-cw")), plan(Scenario.preset("rear-center-ccw"))
c = curves["rear-center"]
for d, trend in (("cw", 1), ("ccw", -1)):
    v = c.per_swivel[d][np.isfinite(c.per_swivel[d])]
    assert np.all(trend * np.diff(v) >= -1e-9), f"t_r ({d}) is monotone as in Fig. 5(d)"
assert cw.s < ccw.s and solutions["rear-center"].s == cw.s, "the earlier crossing, x*, wins"
print(f"x*  (cw)  = {cw.s:+.4f} m at {cw.catch_time:.4f} s")
print(f"x** (ccw) = {ccw.s:+.4f} m at {ccw.catch_time:.4f} s")


def mark_both(ax):
    for sol, name in ((cw, "x*"), (ccw, "x**")):
        ax.plot([sol.s], [sol.catch_time], "v", color="0.2", ms=8, ls="none")
        ax.annotate(f"{name} ({sol.swivel})", (sol.s, sol.catch_time), xytext=(-6, 10),
                    textcoords="offset points", ha="right", fontsize=9)


show("rear-center", extra=mark_both)
"""),
    md(r"""
## (e) No solution

The same rear start with the belt at 1.5 m/s and the object detected at the start of the
window: $t_r$ stays above $t_o$ everywhere (Fig. 5(e)), there is no admissible region, and
`plan()` says so (`status` `no_solution`) instead of returning a catch. This is what happens
when the belt is too fast for the robot, or the robot is busy with the previous object.
"""),
    code(r"""
c, sol = curves["too-fast"], solutions["too-fast"]
assert not c.admissible.any() and not sol.found
print(sol.status.value, "-", sol.message)
show("too-fast")
"""),
]

# ============================================================================ search-convergence

SEARCH = [
    md(r"""
# Search convergence: Algorithm 4.1 against Algorithm 4.2

`plan()` finds the earliest catch in two phases, both counted in `Solution.evaluations` (each
evaluation of $t_r$ is one IK solve and one timing-law call, the expensive part):

1. **bracket phase**: golden-section probes over the searched window until a pair of probes
   brackets the first crossing of $t_r$ and $t_o$ (the paper's "choose $x_{i1}$, $x_{f1}$
   appropriately");
2. **search phase** on that bracket: the paper's binary search (Algorithm 4.1, `bisection`) or its
   improved binary search (Algorithm 4.2, `improved`), which also intersects $t_o$ with the chord
   of $t_r$ (Eqs. 4-5), stopping when $|t_o - t_r| < \delta$ (`tol`).

This notebook shows the iterates of both on the five cases of Fig. 5, how fast
$|t_o - t_r|$ falls per evaluation, and the evaluation counts over a sweep of belt speeds and
tolerances.
"""),
    code(r"""
import dataclasses
import re

import numpy as np
import matplotlib.pyplot as plt

from intercept import Scenario, plan
from intercept.plotting import plot_scenario
from intercept.search import bisection, first_crossing, improved_bisection

CASES = ["front-begin", "front-center", "front-end", "rear-center", "too-fast"]
METHODS = ["bisection", "improved"]
TOL = 1e-4  # s
scenarios = {name: Scenario.preset(name) for name in CASES}
solutions = {(name, m): plan(sc, method=m, tol=TOL) for name, sc in scenarios.items() for m in METHODS}

print(f"{'case':13s} {'method':9s} {'bracket':>7s} {'search':>6s} {'total':>5s}  result")
for (name, m), sol in solutions.items():
    d = sol.details
    result = f"s = {sol.s:+.6f} m ({sol.mode.value})" if sol.found else "no solution"
    print(f"{name:13s} {m:9s} {d['bracket_evaluations']:7d} {d['search_evaluations']:6d} {sol.evaluations:5d}  {result}")
"""),
    md(r"""
## Iterates on the curves

Every evaluation of $t_r$, numbered in order: grey squares are bracket-phase probes (the same
for both methods), red dots the search phase. Bisection halves the bracket each time; the
improved search lands next to the crossing after one chord step and needs a few more to get
within `tol`.
"""),
    code(r"""
fig, axes = plt.subplots(len(CASES), 2, figsize=(15, 5.2 * len(CASES)))
fig.subplots_adjust(left=0.06, right=0.98, top=0.97, bottom=0.05, wspace=0.15, hspace=0.42)
for row, name in zip(axes, CASES):
    for ax, m in zip(row, METHODS):
        _, _, sol = plot_scenario(scenarios[name], m, ax=ax, tol=TOL, legend=False)
        assert sol.to_dict()["s"] == solutions[name, m].to_dict()["s"]
seen = {}  # one legend for all panels; labels differing only in details (", ...", " [...]") merged
for ax in axes.flat:
    for h, lab in zip(*ax.get_legend_handles_labels()):
        seen.setdefault(re.split(r", | \[", lab)[0], h)
fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=6, fontsize=9, frameon=False)
plt.show()
"""),
    md(r"""
## $|t_o - t_r|$ per evaluation

The residual at each evaluation, on a log scale, with the bracket phase shaded and the
tolerance dashed. Unreachable probes ($t_r = \infty$) are left out.
"""),
    code(r"""
fig, axes = plt.subplots(1, len(CASES), figsize=(22, 4.3), sharey=True)
fig.subplots_adjust(left=0.05, right=0.99, top=0.86, bottom=0.2, wspace=0.08)
for ax, name in zip(axes, CASES):
    sc = scenarios[name]
    for m, style in zip(METHODS, (dict(marker="s", color="tab:orange"), dict(marker="o", color="tab:blue"))):
        sol = solutions[name, m]
        x, t_r = np.array(sol.details["iterates"], dtype=float).T
        g = np.abs(np.array([sc.object_arrival_time(v) for v in x]) - t_r)
        k = np.arange(1, len(g) + 1)
        ok = np.isfinite(g)
        ax.semilogy(k[ok], g[ok], ms=4.5, lw=1.2, label=f"{m} ({sol.evaluations} evaluations)", **style)
    n_bracket = solutions[name, "improved"].details["bracket_evaluations"]
    ax.axvspan(0.5, n_bracket + 0.5, color="0.5", alpha=0.15, lw=0, label="bracket phase")
    ax.axhline(TOL, color="black", ls="--", lw=1, label=f"tol = {TOL:g} s")
    ax.set_title(name)
    ax.set_xlabel("evaluation of t_r")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="lower left")
axes[0].set_ylabel("|t_o - t_r| [s]")
plt.show()
"""),
    md(r"""
## The search phase alone

The bracket phase is shared, so the difference between the methods is all in the search phase.
Here `intercept.search.bisection` and `intercept.search.improved_bisection` run directly on the
bracket that `first_crossing` found, with `scenario.robot_arrival_time` as the black-box
$t_r$ (the values at the bracket ends are passed in, so they are not counted).
"""),
    code(r"""
print(f"{'case':13s} {'bracket [m]':>22s} {'tol [s]':>8s} {'4.1':>4s} {'4.2':>4s}")
for name in CASES[:4]:
    sc = scenarios[name]
    c1, c2 = sc.object_line
    lo, hi = solutions[name, "improved"].window
    fc = first_crossing(sc.robot_arrival_time, c1, c2, lo, hi, tol=TOL)
    a, b = fc.bracket
    t_a, t_b = sc.robot_arrival_time(a), sc.robot_arrival_time(b)
    for tol in (1e-2, 1e-4, 1e-6):
        r41 = bisection(sc.robot_arrival_time, c1, c2, a, b, tol=tol, t_r_lo=t_a, t_r_hi=t_b)
        r42 = improved_bisection(sc.robot_arrival_time, c1, c2, a, b, tol=tol, t_r_lo=t_a, t_r_hi=t_b)
        assert r41.converged and r42.converged and abs(r41.root - r42.root) < 1e-2
        print(f"{name:13s} [{a:+.5f}, {b:+.5f}] {tol:8.0e} {r41.evaluations:4d} {r42.evaluations:4d}")
"""),
    md(r"""
## Evaluation counts over belt speeds and tolerances

`plan()` on `front-center` (valley-shaped $t_r$) and `front-end` (decreasing $t_r$) with the belt
speed swept from 0.3 to 1.2 m/s and `tol` from $10^{-2}$ to $10^{-6}$ s. Each cell is the total
count (bracket plus search phase); a cell marked `w` is a waiting catch (the robot is early at the
start of the window: one evaluation), `-` no solution. The right-hand panels show how many
evaluations Algorithm 4.2 saves.
"""),
    code(r"""
SPEEDS = np.round(np.arange(0.3, 1.2001, 0.1), 2)  # m/s
TOLS = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6]  # s
SWEEP = ["front-center", "front-end"]

counts, kinds = {}, {}
for name in SWEEP:
    base = Scenario.preset(name)
    for m in METHODS:
        n = np.zeros((len(TOLS), len(SPEEDS)), dtype=int)
        kind = np.full(n.shape, "", dtype=object)
        for j, v in enumerate(SPEEDS):
            sc = base.replace(conveyor=dataclasses.replace(base.conveyor, speed=float(v)))
            for i, tol in enumerate(TOLS):
                sol = plan(sc, method=m, tol=tol)
                n[i, j] = sol.evaluations
                kind[i, j] = "-" if not sol.found else ("w" if sol.mode.value == "waiting" else "")
        counts[name, m], kinds[name, m] = n, kind
"""),
    code(r"""
fig, axes = plt.subplots(len(SWEEP), 3, figsize=(19, 4.2 * len(SWEEP)))
fig.subplots_adjust(left=0.06, right=0.97, top=0.92, bottom=0.08, wspace=0.25, hspace=0.45)
vmax = max(n.max() for n in counts.values())
for row, name in zip(axes, SWEEP):
    panels = [(counts[name, "bisection"], "Alg. 4.1 (bisection)", "viridis", 0, vmax),
              (counts[name, "improved"], "Alg. 4.2 (improved)", "viridis", 0, vmax),
              (counts[name, "bisection"] - counts[name, "improved"], "saved by 4.2 (4.1 - 4.2)", "RdBu", -15, 15)]
    for ax, (data, title, cmap, lo, hi) in zip(row, panels):
        im = ax.imshow(data, cmap=cmap, vmin=lo, vmax=hi, aspect="auto")
        for i in range(data.shape[0]):
            for j in range(data.shape[1]):
                mark = kinds[name, "improved"][i, j]
                ax.text(j, i, f"{data[i, j]}{mark}", ha="center", va="center", fontsize=8,
                        color="white" if cmap == "viridis" and data[i, j] < 0.6 * vmax else "black")
        ax.set_xticks(range(len(SPEEDS)), [f"{v:.1f}" for v in SPEEDS])
        ax.set_yticks(range(len(TOLS)), [f"{t:.0e}" for t in TOLS])
        ax.set_xlabel("belt speed [m/s]")
        ax.set_ylabel("tol [s]")
        ax.set_title(f"{name}: {title}", fontsize=10)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="evaluations of t_r")
plt.show()
"""),
    code(r"""
for name in SWEEP:
    b, i = counts[name, "bisection"], counts[name, "improved"]
    print(f"{name}: 4.2 uses fewer evaluations than 4.1 in {np.sum(i < b)} of {b.size} settings, "
          f"as many in {np.sum(i == b)}, more in {np.sum(i > b)}")
    for k, tol in enumerate(TOLS):
        print(f"   tol {tol:.0e} s: mean {b[k].mean():5.1f} (4.1) vs {i[k].mean():5.1f} (4.2) evaluations")
for name in SWEEP:  # on average over the speeds, 4.2 is cheaper at every tolerance
    assert np.all(counts[name, "improved"].mean(axis=1) < counts[name, "bisection"].mean(axis=1))
"""),
    md(r"""
Bisection gains one binary digit of $x$ per evaluation, so each tenfold tighter tolerance costs
it about $\log_2 10 \approx 3.3$ more evaluations. The chord step of Algorithm 4.2 is exact for a
straight $t_r$ and converges much faster near a smooth crossing, so its count grows slowly with
the tolerance and the saving widens as `tol` shrinks. At a coarse tolerance an unlucky case can
cost 4.2 one or two evaluations more than 4.1 (the red cells, if any): each of its iterations
evaluates both the midpoint and the chord point, and bisection's midpoint sometimes happens to
land within `tol` first. The bracket phase (a few golden-section probes, the same for both
methods) is a fixed cost on top; a waiting catch costs one evaluation.
"""),
]


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for name, cells in (("arrival-time-curves", ARRIVAL), ("search-convergence", SEARCH)):
        nbformat.write(notebook(cells), OUT / f"{name}.ipynb")
        print("wrote", OUT / f"{name}.ipynb")


if __name__ == "__main__":
    main()
