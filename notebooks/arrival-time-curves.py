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
# # Robot and object arrival time curves: the five cases of the paper's Fig. 5
#
# Shin et al. (CIRA 2007) sort the start poses of the robot relative to the belt into four
# positions (their Fig. 4: front beginning, front centre, front end, rear centre) and show the
# shape of the robot arrival time $t_r(x)$ that each one gives against the object arrival time
# $t_o(x) = c_1 x + c_2$ (their Fig. 5 (a)-(e)). The catch is admissible where
# $t_r(x) \le t_o(x)$; the earliest catch is the first intersection of the two curves.
#
# This notebook reproduces the five cases with the shipped UR5 presets (`intercept scenarios`
# lists them). In the curve panels $t_o$ is the solid black line and $t_r$ dashed (the paper
# draws $t_r$ dotted), the admissible region is green and the planned catch is the star. The
# panels above them show each start pose from above: the belt with its tracking window (green),
# the robot base, the arm's joint chain at $q_0$ projected on the xy plane, the tool (red cross)
# and the object (brown diamond) when the robot starts.

# %%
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


# %%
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


# %% [markdown]
# Each case in turn, larger, with a check that the curve has the shape the paper describes
# (the checks fail the notebook, and so the test suite, if a model change breaks a case).

# %%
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


# %% [markdown]
# ## (a) Front beginning: $t_r$ increasing
#
# The tool starts above the beginning of the tracking window (Fig. 4(a)). Every point further
# down the belt is further from the tool, so $t_r$ increases along the belt, as does $t_o$: the
# curves cross once and the robot catches the object where they meet. In this preset the robot
# only starts at $t_{now} = 1$ s, when the object has already passed $s = -0.3$ m, so the search
# starts there: the start of the window is greyed out in the search plots.

# %%
s, t_r, t_o = searched("front-begin")
assert np.all(np.diff(t_r) >= -1e-9), "t_r increases over the searched window"
assert solutions["front-begin"].mode.value == "optimal"
show("front-begin")

# %% [markdown]
# ## (b) Front centre: $t_r$ parabolic
#
# The tool starts above the middle of the window (Fig. 4(b)): $t_r$ is smallest under the tool
# and grows towards both ends, a valley (Fig. 5(b)). $t_o$ can cross it twice, on the way down
# and on the way up; the first crossing is the catch. As the paper argues, the search can keep
# to the left branch: right of the valley the robot could wait under its start pose instead.
# Here the second crossing would lie beyond the end of the window.

# %%
s, t_r, t_o = searched("front-center")
i = int(np.argmin(t_r))
assert 0 < i < len(t_r) - 1, "the valley of t_r lies inside the window"
assert np.all(np.diff(t_r[: i + 1]) <= 1e-9) and np.all(np.diff(t_r[i:]) >= -1e-9), "t_r falls, then rises"
print(f"valley of t_r at s = {s[i]:+.4f} m, t_r = {t_r[i]:.4f} s")
show("front-center")

# %% [markdown]
# ## (c) Front end: $t_r$ decreasing
#
# The tool starts above the end of the window (Fig. 4(c)): the further down the belt, the closer
# to the tool, so $t_r$ decreases (Fig. 5(c)) while $t_o$ increases: one crossing, the catch.

# %%
s, t_r, t_o = searched("front-end")
assert np.all(np.diff(t_r) <= 1e-9), "t_r decreases over the searched window"
show("front-end")

# %% [markdown]
# ## (d) Rear centre: two swivel curves
#
# The tool starts behind the robot (Fig. 4(d)). The base (swivel) joint can turn either way to
# bring the tool over the belt, and each direction gives its own curve: turning clockwise, $t_r$
# increases along the belt; turning counter-clockwise, it decreases (Fig. 5(d)). Each crosses
# $t_o$ once, at $x^*$ and $x^{**}$; the paper takes the one with the smaller $x$. With
# `swivel: any` the planner searches the faster of the two directions at every point (the pale
# band), whose first crossing is that smaller one. The presets `rear-center-cw` and
# `rear-center-ccw` force one direction, as a manufacturer's cable-winding limit on the swivel
# axis would: then only one curve is available. Here the counter-clockwise turn cannot reach the
# start of the window within the joint limits (a gap in its curve).

# %%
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

# %% [markdown]
# ## (e) No solution
#
# The same rear start with the belt at 1.5 m/s and the object detected at the start of the
# window: $t_r$ stays above $t_o$ everywhere (Fig. 5(e)), there is no admissible region, and
# `plan()` says so (`status` `no_solution`) instead of returning a catch. This is what happens
# when the belt is too fast for the robot, or the robot is busy with the previous object.

# %%
c, sol = curves["too-fast"], solutions["too-fast"]
assert not c.admissible.any() and not sol.found
print(sol.status.value, "-", sol.message)
show("too-fast")

# %% [markdown]
# ## Every IK branch
#
# The cases above keep the start configuration's shoulder / elbow / wrist flags (`"branch":
# "start"`), as the paper does. The arm's closed-form IK gives up to 8 configurations of each
# grasp pose; with `"branch": "any"` (the default for a user's scenario) $t_r$ is the minimum over
# all of them, each with its 2$\pi$ representatives within the joint limits and both base
# directions. Here the rear start of (d) catches earlier on a shoulder-back configuration: the
# dotted curve is the start branch's (Fig. 5(d)), the solid band the all-branch minimum that the
# planner searches.

# %%
name = "rear-center-any-branch"
scenarios[name] = Scenario.preset(name)
solutions[name] = plan(scenarios[name])
curves[name] = arrival_curves(scenarios[name], samples=400)
CASES[name] = " with every IK branch"
start = solutions["rear-center"]
anyb = solutions[name]
c = curves[name]
assert c.start_branch is not None and np.all(c.t_r[np.isfinite(c.start_branch)] <= c.start_branch[np.isfinite(c.start_branch)] + 1e-12)
assert anyb.catch_time < start.catch_time, "another branch catches earlier"
print(f"start branch ({start.branch}): catch at {start.catch_time:.4f} s; any branch ({anyb.branch}, {anyb.swivel}): {anyb.catch_time:.4f} s")
show(name)

# %% [markdown]
# ## At rest or moving with the belt
#
# The paper's $t_r$ brings the tool to the grasp pose at rest, so the object meets a stationary
# gripper. Industrial conveyor tracking instead arrives *moving with the belt*: the scenario key
# `"catch": "velocity-matched"` makes $t_r(s)$ the minimum time to the grasp pose with joint
# velocity $\dot q_f = J(q_f)^+ [v_{belt}; 0]$ (Ruckig; for the trapezoid law with unlimited
# jerk), and `"grasp_hold"` adds a stretch where the tool follows the object. How much later (or
# earlier: arriving moving saves the braking where the arm already moves along the belt) is the
# velocity-matched catch, across belt speeds?

# %%
import dataclasses

speeds = np.linspace(0.2, 1.2, 6)
rows = []
for name in ("front-center", "rear-center"):
    base = Scenario.preset(name)
    for v in speeds:
        sc_rest = base.replace(conveyor=dataclasses.replace(base.conveyor, speed=float(v)))
        sc_vm = sc_rest.replace(catch="velocity-matched")
        a, b = plan(sc_rest), plan(sc_vm)
        rows.append((name, v, a.catch_time if a.found else np.nan, b.catch_time if b.found else np.nan))
        if b.found:  # the meeting is exact and the tool moves with the belt there
            assert abs(b.catch_time - sc_vm.object_arrival_time(b.s)) < 1e-9 and b.robot_arrival == b.catch_time
for name, v, t_rest, t_vm in rows:
    print(f"{name:13s} belt {v:.1f} m/s: at rest {t_rest:.4f} s, velocity-matched {t_vm:.4f} s, difference {1e3 * (t_vm - t_rest):+7.1f} ms")

fig, ax = plt.subplots(figsize=(7, 3.2))
for name, marker in (("front-center", "o"), ("rear-center", "s")):
    r = [(v, 1e3 * (t_vm - t_rest)) for n, v, t_rest, t_vm in rows if n == name]
    ax.plot([x for x, _ in r], [y for _, y in r], marker=marker, label=name)
ax.axhline(0.0, color="0.3", lw=0.8)
ax.set_xlabel("belt speed [m/s]")
ax.set_ylabel("velocity-matched - at rest [ms]")
ax.set_title("Catch time of the velocity-matched rule against the at-rest one (UR5, trapezoid law)")
ax.legend()
ax.grid(True, lw=0.3, alpha=0.5)
plt.show()

# %% [markdown]
# The joint trajectories of the front-centre catch under both rules (250 Hz samples): at rest every
# joint velocity comes to zero at the catch and the robot waits if it is early; velocity-matched,
# the joints arrive with $J^+ v_{belt}$ and then follow the object for a 0.3 s hold.

# %%
from intercept.plotting import plot_joint_trajectory

sc_rest = Scenario.preset("front-center")
sc_hold = sc_rest.replace(catch="velocity-matched", grasp_hold=0.3)
fig, axes = plt.subplots(3, 2, figsize=(12, 7), sharex="col")
for col, sc in enumerate((sc_rest, sc_hold)):
    sol = plan(sc)
    traj = sol.trajectory(dt=0.004)
    plot_joint_trajectory(traj, sc.robot, axes=axes[:, col])
    axes[0, col].set_title(f"{sc.catch}" + (f", hold {sc.grasp_hold:g} s" if sc.grasp_hold else "")
                           + f": catch at {sol.catch_time:.3f} s", pad=28)
    hold = np.array(traj.phase) == "hold"
    if hold.any():  # the tool stays on the moving object during the hold
        on_object = np.array([sc.conveyor.grasp_position(sc.object_position(t)) for t in traj.t[hold]])
        assert np.abs(traj.tool[hold] - on_object).max() < 1e-6
        for ax in axes[:, col]:
            ax.axvspan(traj.t[hold][0], traj.t[hold][-1], color="tab:green", alpha=0.12, lw=0)
fig.tight_layout()
plt.show()
