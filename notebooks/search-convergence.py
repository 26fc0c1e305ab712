# ---
# jupyter:
#   jupytext:
#     notebook_metadata_filter: kernelspec,-jupytext.text_representation.jupytext_version
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Search convergence: Algorithms 4.1, 4.2 and the safeguarded Newton search
#
# `plan()` finds the earliest catch in these steps, all counted in `Solution.evaluations` (each
# evaluation of $t_r$ is one IK solve and one timing-law call, the expensive part):
#
# 0. **table**: $t_r$ of every IK branch at the nodes of a grid over the tracking window, once per
#    robot, belt, start state and rules (shared by every later object; `details["table_evaluations"]`
#    counts it in the plan that built it);
# 1. **bracket phase**: the table's nodes bracket the first crossing of $t_r$ and $t_o$ on each piece
#    (the paper's "choose $x_{i1}$, $x_{f1}$ appropriately"); further points only at a piece's start
#    or where an admissible window may be narrower than the grid (grey squares); exact piece edges
#    are counted in `details["edge_evaluations"]`;
# 2. **search phase** on that bracket: the paper's binary search (Algorithm 4.1, `bisection`), its
#    improved binary search (Algorithm 4.2, `improved`), which also intersects $t_o$ with the chord
#    of $t_r$ (Eqs. 4-5), or the safeguarded Newton search (`newton`, `plan()`'s default: the root
#    of the parabola through the bracket's ends and the next table node, then Newton steps with
#    $dt_r/ds$ from the IK Jacobian), all stopping when $|t_o - t_r| < \delta$ (`tol`).
#
# This notebook shows the iterates of the three on the five cases of Fig. 5, how fast
# $|t_o - t_r|$ falls per evaluation, the search phase against scipy's `brentq` and `toms748` on
# the same brackets, and the evaluation counts over a sweep of belt speeds and tolerances.

# %%
import dataclasses
import re

import numpy as np
import matplotlib.pyplot as plt

from intercept import Scenario, plan
from intercept.plotting import plot_scenario
from scipy.optimize import brentq, toms748

from intercept.search import bisection, first_crossing, improved_bisection, newton
from intercept.search.peers import peer_evaluations

CASES = ["front-begin", "front-center", "front-end", "rear-center", "too-fast"]
METHODS = ["bisection", "improved", "newton"]
TOL = 1e-4  # s
scenarios = {name: Scenario.preset(name) for name in CASES}
solutions = {(name, m): plan(sc, method=m, tol=TOL) for name, sc in scenarios.items() for m in METHODS}

print(f"{'case':13s} {'method':9s} {'table':>5s} {'bracket':>7s} {'search':>6s} {'edges':>5s} {'total':>5s} {'dt_r/ds':>7s}  result")
for (name, m), sol in solutions.items():
    d = sol.details
    phases = d["iterate_phases"]
    result = f"s = {sol.s:+.6f} m ({sol.mode.value})" if sol.found else "no solution"
    print(f"{name:13s} {m:9s} {d['table_evaluations']:5d} {phases.count('bracket'):7d} {phases.count('search'):6d} "
          f"{d['edge_evaluations']:5d} {sol.evaluations:5d} {d['derivative_evaluations']:7d}  {result}")

# %% [markdown]
# ## Iterates on the curves
#
# Every evaluation of $t_r$ after the table (grey ticks), numbered in order: grey squares are
# bracket-phase probes (the same for every method), red dots the search phase. Bisection halves the
# bracket each time; the improved search lands next to the crossing after one chord step and needs
# a few more to get within `tol`; the Newton search's first point, the parabola's root through three
# table nodes, is usually within `tol` already.

# %%
fig, axes = plt.subplots(len(CASES), 3, figsize=(22, 5.2 * len(CASES)))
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

# %% [markdown]
# ## $|t_o - t_r|$ per evaluation
#
# The residual at each evaluation, on a log scale, with the bracket phase shaded and the
# tolerance dashed. Unreachable probes ($t_r = \infty$) are left out.

# %%
fig, axes = plt.subplots(1, len(CASES), figsize=(22, 4.3), sharey=True)
fig.subplots_adjust(left=0.05, right=0.99, top=0.86, bottom=0.2, wspace=0.08)
for ax, name in zip(axes, CASES):
    sc = scenarios[name]
    for m, style in zip(METHODS, (dict(marker="s", color="tab:orange"), dict(marker="o", color="tab:blue"),
                                  dict(marker="^", color="tab:green"))):
        sol = solutions[name, m]
        x, t_r = np.array(sol.details["iterates"], dtype=float).reshape(-1, 2).T
        g = np.abs(np.array([sc.object_arrival_time(v) for v in x]) - t_r)
        k = np.arange(1, len(g) + 1)
        ok = np.isfinite(g)
        ax.semilogy(k[ok], g[ok], ms=4.5, lw=1.2, label=f"{m} ({sol.evaluations} evaluations)", **style)
    phases = solutions[name, "improved"].details["iterate_phases"]
    for j, ph in enumerate(phases):
        if ph == "bracket":
            ax.axvspan(j + 0.5, j + 1.5, color="0.5", alpha=0.15, lw=0, label="bracket phase" if j == phases.index("bracket") else None)
    ax.axhline(TOL, color="black", ls="--", lw=1, label=f"tol = {TOL:g} s")
    ax.set_title(name)
    ax.set_xlabel("evaluation of t_r")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="lower left")
axes[0].set_ylabel("|t_o - t_r| [s]")
plt.show()


# %% [markdown]
# ## The search phase alone
#
# The bracket phase is shared, so the difference between the methods is all in the search phase.
# Here `intercept.search.bisection`, `improved_bisection` and `newton` (here without a derivative:
# its Muller steps) run directly on the bracket that `first_crossing` found, with
# `scenario.robot_arrival_time` as the black-box $t_r$ (the values at the bracket ends are passed
# in, so they are not counted), next to scipy's `brentq` and `toms748` on the same bracket, stopped
# at the first point within `tol` like the searches (the reference peers).

# %%
print(f"{'case':13s} {'bracket [m]':>22s} {'tol [s]':>8s} {'4.1':>4s} {'4.2':>4s} {'newton':>6s} {'brentq':>6s} {'toms748':>7s}")
rows = []
for name in CASES[:4]:
    sc = scenarios[name]
    c1, c2 = sc.object_line
    lo, hi = solutions[name, "improved"].window
    fc = first_crossing(sc.robot_arrival_time, c1, c2, lo, hi, tol=TOL)
    a, b = fc.bracket
    t_a, t_b = sc.robot_arrival_time(a), sc.robot_arrival_time(b)
    g = lambda x, sc=sc, c1=c1, c2=c2: c1 * x + c2 - sc.robot_arrival_time(x)
    for tol in (1e-2, 1e-4, 1e-6):
        r41 = bisection(sc.robot_arrival_time, c1, c2, a, b, tol=tol, t_r_lo=t_a, t_r_hi=t_b)
        r42 = improved_bisection(sc.robot_arrival_time, c1, c2, a, b, tol=tol, t_r_lo=t_a, t_r_hi=t_b)
        rn = newton(sc.robot_arrival_time, c1, c2, a, b, tol=tol, t_r_lo=t_a, t_r_hi=t_b)
        assert r41.converged and r42.converged and rn.converged and abs(r41.root - rn.root) < 1e-2
        nb = peer_evaluations(brentq, g, a, b, g(a), g(b), tol, xtol=1e-14)
        nt = peer_evaluations(toms748, g, a, b, g(a), g(b), tol, xtol=1e-14)
        rows.append((r41.evaluations, r42.evaluations, rn.evaluations, nb, nt))
        print(f"{name:13s} [{a:+.5f}, {b:+.5f}] {tol:8.0e} {r41.evaluations:4d} {r42.evaluations:4d} "
              f"{rn.evaluations:6d} {nb:6d} {nt:7d}")
mean = np.mean(rows, axis=0)
print("mean:", "  ".join(f"{k} {v:.2f}" for k, v in zip(("4.1", "4.2", "newton", "brentq", "toms748"), mean)))
assert mean[2] <= mean[1] <= mean[0]  # newton no dearer than 4.2, 4.2 no dearer than 4.1

# %% [markdown]
# ## Evaluation counts over belt speeds and tolerances
#
# `plan()` on `front-center` (valley-shaped $t_r$) and `front-end` (decreasing $t_r$) with the belt
# speed swept from 0.3 to 1.2 m/s and `tol` from $10^{-2}$ to $10^{-6}$ s. Each cell is the total
# count (bracket plus search phase); a cell marked `w` is a waiting catch (the robot is early at the
# start of the window: one evaluation), `-` no solution. The right-hand panels show how many
# evaluations Algorithm 4.2 saves.

# %%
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
                sol = plan(sc.replace(), method=m, tol=tol)  # a fresh t_r cache, the table shared
                n[i, j] = sol.details["iterate_phases"].count("search")  # Alg. 4.1 / 4.2's own points
                kind[i, j] = "-" if not sol.found else ("w" if sol.mode.value == "waiting" else "")
        counts[name, m], kinds[name, m] = n, kind

# %%
fig, axes = plt.subplots(len(SWEEP), 4, figsize=(25, 4.2 * len(SWEEP)))
fig.subplots_adjust(left=0.06, right=0.97, top=0.92, bottom=0.08, wspace=0.25, hspace=0.45)
vmax = max(n.max() for n in counts.values())
for row, name in zip(axes, SWEEP):
    panels = [(counts[name, "bisection"], "Alg. 4.1 (bisection)", "viridis", 0, vmax),
              (counts[name, "improved"], "Alg. 4.2 (improved)", "viridis", 0, vmax),
              (counts[name, "newton"], "safeguarded Newton (default)", "viridis", 0, vmax),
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

# %%
for name in SWEEP:
    b, i = counts[name, "bisection"], counts[name, "improved"]
    print(f"{name}: 4.2 uses fewer evaluations than 4.1 in {np.sum(i < b)} of {b.size} settings, "
          f"as many in {np.sum(i == b)}, more in {np.sum(i > b)}")
    for k, tol in enumerate(TOLS):
        print(f"   tol {tol:.0e} s: mean {b[k].mean():5.1f} (4.1) vs {i[k].mean():5.1f} (4.2) evaluations")
for name in SWEEP:  # on average over the speeds, 4.2 is never dearer, and cheaper wherever 4.1 needs more than one point
    imp, bis = counts[name, "improved"].mean(axis=1), counts[name, "bisection"].mean(axis=1)
    assert np.all(imp <= bis) and np.all((imp < bis) | (bis <= 1.0))
    new = counts[name, "newton"].mean(axis=1)
    print(f"{name}: newton mean per tol {np.round(new, 2).tolist()} against 4.2 {np.round(imp, 2).tolist()}")
    assert np.all(new <= imp + 1e-12)  # and the Newton search never dearer than 4.2 on average

# %% [markdown]
# Bisection gains one binary digit of $x$ per evaluation, so each tenfold tighter tolerance costs
# it about $\log_2 10 \approx 3.3$ more evaluations. The chord step of Algorithm 4.2 is exact for a
# straight $t_r$ and converges much faster near a smooth crossing, so its count grows slowly with
# the tolerance and the saving widens as `tol` shrinks. The Newton search starts from the root of a
# parabola through three table nodes (free values) and then takes Newton steps (quadratic
# convergence): most cells need one evaluation, the tightest tolerances two. At a coarse tolerance an unlucky case can
# cost 4.2 one or two evaluations more than 4.1 (the red cells, if any): each of its iterations
# evaluates both the midpoint and the chord point, and bisection's midpoint sometimes happens to
# land within `tol` first. The bracket phase costs nothing here: the arrival table (about 30 points over the window, built once per
# robot, belt and start state and shared by every object) brackets the crossing, so the counts
# above are the search phase's own points (what Algorithms 4.1 and 4.2 differ in; exact piece
# edges and the joint target's evaluation come on top, the same for both); at `tol = 1e-2` a table
# node is often already within `tol` of the crossing.
