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
# # Verifying the search against the CasADi NLP
#
# `plan()` finds the earliest catch with a one-dimensional search on $t_o - t_r$ (Algorithm 4.2,
# stopping when $|t_o - t_r| < \delta$). `intercept.optim.solve_rendezvous` states the same
# question as a nonlinear program over the catch time $T$ and the joint target $q_f$ and hands it to
# a gradient-based solver:
#
# * `endpoint`: minimise $T$ subject to the grasp pose at $s(T)$, the joint limits, the swivel rule
#   and, per joint, $|q_{f,j} - q_{0,j}| \le D_j(T - t_{now})$, where $D_j$ is the distance the
#   trapezoid law covers in the available time. Its feasible set is exactly the search's admissible
#   region $t_r(s) \le t_o(s)$, so its optimum is the exact earliest catch, with no tolerance;
# * `trajectory`: direct multiple shooting with $N$ intervals of piecewise-constant joint
#   accelerations, a free final time and the velocity and acceleration bounds at every node. It
#   cannot represent every trapezoid exactly, so its catch is a little later when the trapezoid has a
#   cruise phase.
#
# Both are solved by `ipopt` (interior point) or `sqp-osqp` (SQP with OSQP for the QPs). These are
# local solvers: started far from the answer they can stop at a later local optimum, or declare the
# problem (locally) infeasible. With `warm_start="cold"` the NLP starts from a grid of IK
# points of every IK branch and swivel direction and never sees the search's answer, so agreement
# is an independent check;
# `warm_start="search"` (the default of `plan(method="casadi")`) starts it at the search's catch and
# polishes it.
#
# This notebook compares the two on a seeded batch of variants of the presets, looks at every case
# where they disagree, and then shows the offline check a user can run on a planner's choice: the
# catch time and point, the swivel direction and the IK branch, against the NLP.

# %%
import time
from collections import Counter

import numpy as np
import matplotlib.pyplot as plt

from intercept import Scenario, plan
from intercept.models.timing import trapezoid_time
from intercept.optim import solve_rendezvous
from intercept.optim.trajectory import trapezoid_guess
from intercept.plotting import arrival_curves, plot_arrival_curves

TOL = 1e-4      # s, the search's tolerance on |t_o - t_r|
T_TOL = 1e-3    # s, agreement of catch times
Q_TOL = 1e-3    # rad, agreement of joint targets
DEAD = 1e-6     # rad: a base motion below this counts as no swivel at all
SEED, N_BATCH = 2, 200
N_TRAJ = 40     # trajectory NLP (ipopt) on the first N_TRAJ scenarios of the batch
N_SQP_TRAJ = 6  # trajectory NLP (sqp-osqp, ~0.4-3 s a solve) on a few of them
BASES = ["front-begin", "front-center", "front-end", "rear-center"]


def variant(i, rng):
    # A preset with the belt speed, the detection position, the start time and the swivel rule drawn.
    base = BASES[i % len(BASES)]
    d = Scenario.preset(base).to_dict()
    d["name"] = f"{base}-{i:03d}"
    d["conveyor"]["speed"] = round(float(rng.uniform(0.3, 1.5)), 3)
    d["object"]["s_detect"] = round(float(d["object"]["s_detect"] + rng.uniform(-0.4, 0.2)), 3)
    t_now = d["t_now"] + rng.uniform(-0.3, 0.3) if base == "front-begin" else rng.uniform(0.0, 0.3)
    d["t_now"] = round(float(t_now), 3)
    d["swivel"] = str(rng.choice(["any", "cw", "ccw"]))
    return Scenario.from_dict(d)


rng = np.random.default_rng(SEED)
batch = [variant(i, rng) for i in range(N_BATCH)]
speeds = [sc.conveyor.speed for sc in batch]
print(f"{len(batch)} scenarios (seed {SEED}): belt {min(speeds):.2f}-{max(speeds):.2f} m/s, "
      f"t_now {min(sc.t_now for sc in batch):.2f}-{max(sc.t_now for sc in batch):.2f} s")
print("swivel rules:", dict(Counter(sc.swivel for sc in batch)))


# %% [markdown]
# ## One comparison: catch time, catch point, swivel and IK branch
#
# `compare()` puts a search answer (a `Solution`) next to an NLP answer (an `NLPResult`) and says
# whether they agree, and if not, why. The IK branch of a UR5 target is read off the signs of the
# elbow joint $q_3$ and of the second wrist joint $q_5$ (the shoulder branch is the base angle's
# side, covered by the swivel and $|\Delta q|$). The swivel direction is taken from the base joint's
# motion on both sides, with motions under `DEAD` counted as none (the search labels a 1e-7 rad turn
# in the forced direction `cw`, the NLP calls a bound-active zero turn `none`).

# %%
def branch(q):
    return f"elbow {'+' if q[2] >= 0 else '-'}, wrist {'+' if q[4] >= 0 else '-'}"


def swivel_of(sc, q):
    d = float(q[0] - sc.q0[0])
    return "none" if abs(d) < DEAD else ("ccw" if d * sc.robot.base_axis_sign > 0 else "cw")


def compare(sc, sol, nlp):
    # One table row: the search's answer, the NLP's, and a verdict with its reason.
    row = dict(name=sc.name, search_found=sol.found, nlp_found=nlp.success, nlp_status=nlp.status.value,
               mode=sol.mode.value if sol.found else "-", dT=np.nan, ds=np.nan, dq=np.nan, residual=np.nan)
    if sol.found:
        row.update(s_search=sol.s, T_search=sol.catch_time, swivel_search=swivel_of(sc, sol.q), branch_search=branch(sol.q),
                   residual=abs(sol.object_arrival - sol.robot_arrival))
    if nlp.success:
        row.update(s_nlp=nlp.s, T_nlp=nlp.catch_time, swivel_nlp=swivel_of(sc, nlp.q_f), branch_nlp=branch(nlp.q_f))
    if not sol.found and not nlp.success:
        how = "reports it infeasible" if nlp.status.value == "infeasible" else f"did not converge ({nlp.status.value})"
        return {**row, "agree": nlp.status.value == "infeasible", "kind": "no catch" if how[0] == "r" else "NLP failed",
                "reason": f"no catch: the search finds no crossing, the NLP {how}"}
    if sol.found != nlp.success:
        if sol.found:
            kind = "NLP locally infeasible" if nlp.status.value == "infeasible" else "NLP failed"
            return {**row, "agree": False, "kind": kind,
                    "reason": f"status mismatch: the search catches at T = {sol.catch_time:.4f} s, the NLP {nlp.status.value} ({nlp.return_status})"}
        return {**row, "agree": False, "kind": "search missed a catch",
                "reason": f"status mismatch: the NLP catches at T = {nlp.catch_time:.4f} s, the search finds none"}
    dT, ds = nlp.catch_time - sol.catch_time, nlp.s - sol.s
    dq = float(np.max(np.abs(np.asarray(nlp.q_f) - sol.q)))
    row.update(dT=dT, ds=ds, dq=dq)
    if dT > T_TOL:
        return {**row, "agree": False, "kind": "NLP later (local optimum)",
                "reason": f"the NLP catches {dT:.3f} s later, at s = {nlp.s:+.3f} m instead of {sol.s:+.3f} m: a later local optimum"}
    if dT < -T_TOL:
        return {**row, "agree": False, "kind": "search missed an earlier catch",
                "reason": f"the NLP catches {-dT:.3f} s earlier, at s = {nlp.s:+.3f} m"}
    if row["swivel_search"] != row["swivel_nlp"]:
        return {**row, "agree": False, "kind": "swivel differs", "reason": f"swivel {row['swivel_search']} vs {row['swivel_nlp']}"}
    if row["branch_search"] != row["branch_nlp"]:
        return {**row, "agree": False, "kind": "branch differs", "reason": f"IK branch {row['branch_search']} vs {row['branch_nlp']}"}
    if dq > Q_TOL:
        return {**row, "agree": False, "kind": "targets differ", "reason": f"|dq|max = {dq:.2g} rad > {Q_TOL:g} rad"}
    if sol.mode.value == "waiting":
        return {**row, "agree": True, "kind": "waiting", "reason": f"waiting at the window start: both at T = t_o(s_lo), |dT| = {abs(dT):.1e} s"}
    return {**row, "agree": True, "kind": "crossing",
            "reason": f"|dT| = {abs(dT):.1e} s, search residual |t_o - t_r| = {row['residual']:.1e} s < tol"}


# %% [markdown]
# ## The batch
#
# For every scenario: the search (`plan`, improved, `tol` = 1e-4 s), and the endpoint NLP three
# ways: ipopt cold, ipopt warm-started at the search's catch, sqp-osqp cold. Times are wall-clock per
# call, the start points included (the cold start's 201-point IK table of every curve, the warm
# start's search); each NLP is built once per robot and back end (the first call) and reused, and
# the scenario's arrival table along the belt is built once beforehand and shared.

# %%
def relabel_catch(ax, who="search"):
    # plot_arrival_curves labels its star "catch (mode)": say whose catch it is.
    for line in ax.get_lines():
        if line.get_label().startswith("catch ("):
            line.set_label(f"{who} {line.get_label()}")


def timed(f, *args, **kw):
    t0 = time.perf_counter()
    out = f(*args, **kw)
    return out, time.perf_counter() - t0


t_start = time.perf_counter()
runs = []
for sc in batch:
    sc.arrival_model.table()  # build the arrival table outside the timings
    sol, t_search = timed(plan, sc, method="improved", tol=TOL)
    cold, t_cold = timed(solve_rendezvous, sc, formulation="endpoint", solver="ipopt", warm_start="cold")
    warm, t_warm = timed(solve_rendezvous, sc, formulation="endpoint", solver="ipopt", warm_start="search")
    sqp, t_sqp = timed(solve_rendezvous, sc, formulation="endpoint", solver="sqp-osqp", warm_start="cold")
    runs.append(dict(sc=sc, sol=sol, cold=cold, warm=warm, sqp=sqp,
                     times={"search": t_search, "endpoint ipopt cold": t_cold, "endpoint ipopt warm": t_warm,
                            "endpoint sqp-osqp cold": t_sqp},
                     cmp={k: compare(sc, sol, r) for k, r in (("cold", cold), ("warm", warm), ("sqp", sqp))}))
print(f"{len(runs)} scenarios in {time.perf_counter() - t_start:.1f} s")

print(f"\n{'search':18s} {'ipopt cold':>24s} {'ipopt warm':>24s} {'sqp-osqp cold':>24s}")
table = Counter((r["sol"].status.value + (f" ({r['sol'].mode.value})" if r["sol"].found else ""),
                 r["cold"].status.value, r["warm"].status.value, r["sqp"].status.value) for r in runs)
for (s, c, w, q), n in sorted(table.items()):
    print(f"{s:18s} {c:>24s} {w:>24s} {q:>24s}  x {n}")

# %% [markdown]
# The key facts, asserted (a regression in the search or in the NLP breaks this notebook, and so
# the test suite):
#
# 1. no NLP, cold or warm, ipopt or sqp-osqp, finds a catch in a scenario where the search finds none;
# 2. where both find a catch, the cold NLP is never earlier than the search by more than `T_TOL`: the
#    search did not miss an earlier catch;
# 3. every catch of the search is confirmed by the endpoint NLP started from it (ipopt warm): same
#    catch time within `T_TOL`, same swivel, same IK branch, joint targets within `Q_TOL`.

# %%
n_catch = sum(r["sol"].found for r in runs)
for r in runs:
    for k in ("cold", "warm", "sqp"):
        c = r["cmp"][k]
        assert c["kind"] != "search missed a catch", (r["sc"].name, k, c["reason"])
        assert c["kind"] != "search missed an earlier catch", (r["sc"].name, k, c["reason"])
    if r["sol"].found:
        assert r["cmp"]["warm"]["agree"], (r["sc"].name, r["cmp"]["warm"]["reason"])
agree = {k: sum(r["cmp"][k]["agree"] for r in runs) for k in ("cold", "warm", "sqp")}
print(f"search catches in {n_catch} of {len(runs)} scenarios, none in {len(runs) - n_catch}")
for k, label in (("cold", "ipopt cold"), ("warm", "ipopt warm"), ("sqp", "sqp-osqp cold")):
    print(f"endpoint {label:14s} agrees with the search on {agree[k]:3d} of {len(runs)}")


# %% [markdown]
# ## Catch-time differences
#
# $\Delta T = T_{NLP} - T_{search}$ over the scenarios where both find a catch, on a log scale of
# $|\Delta T|$, one panel per NLP variant. The search stops at a point with $|t_o - t_r| < \delta$
# (its residual) and reports $\max(t_r, t_o)$ there; the NLP's $T$ is exact. Near the crossing
# $t_o - t_r$ changes at the rate $c_1 - t_r'$ along the belt ($c_1 = 1/v$, $t_r' = dt_r/ds$), so:
#
# * a search point on the **admissible side** ($t_r \le t_o$, the robot a little early) reports
#   $t_o$, later than the exact catch by $|t_o - t_r| \cdot c_1 / |c_1 - t_r'|$: the NLP is earlier;
# * a point on the **late side** ($t_r > t_o$ by less than $\delta$) reports $t_r$, off by
#   $|t_o - t_r| \cdot |t_r'| / |c_1 - t_r'|$: the NLP is later where $t_r$ increases.
#
# Either way $|\Delta T|$ is of the order of the residual (right panel), larger where $t_r$ runs
# nearly parallel to $t_o$. Waiting catches (the robot early at the start of the part of the window
# it can use) carry no search error: both answers sit on the same bound, and differ only by the
# precision with which each locates it.

# %%
def both(k, kind=None):
    return [r for r in runs if r["cmp"][k]["search_found"] and r["cmp"][k]["nlp_found"] and (kind is None or r["cmp"][k]["kind"] == kind)]


def late_side(r):
    return r["sol"].robot_arrival > r["sol"].object_arrival


fig, axes = plt.subplots(1, 4, figsize=(22, 4.6))
fig.subplots_adjust(left=0.04, right=0.99, bottom=0.15, top=0.9, wspace=0.25)
bins = np.logspace(-12, 0, 49)
for ax, (k, label) in zip(axes, (("cold", "ipopt, cold"), ("warm", "ipopt, warm start"), ("sqp", "sqp-osqp, cold"))):
    rs = both(k)
    groups = [("waiting", [r for r in rs if r["sol"].mode.value == "waiting"], "tab:olive"),
              ("crossing, NLP earlier", [r for r in rs if r["sol"].mode.value != "waiting" and r["cmp"][k]["dT"] <= 0], "tab:blue"),
              ("crossing, NLP later", [r for r in rs if r["sol"].mode.value != "waiting" and r["cmp"][k]["dT"] > 0], "tab:red")]
    data = [np.clip([abs(r["cmp"][k]["dT"]) for r in g], 1e-12, None) for _, g, _ in groups]
    ax.hist(data, bins=bins, stacked=True, color=[c for *_, c in groups], label=[f"{n} ({len(g)})" for n, g, _ in groups])
    ax.axvline(TOL, color="black", ls="--", lw=1, label=f"search tol {TOL:g} s")
    ax.axvline(T_TOL, color="tab:red", ls=":", lw=1.5, label=f"T_TOL {T_TOL:g} s")
    ax.set_xscale("log")
    ax.set_xlabel("|T_NLP - T_search| [s]  (< 1e-12 in the first bin)")
    ax.set_title(f"endpoint NLP ({label}) minus search", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
axes[0].set_ylabel("scenarios")

ax = axes[3]
rs = both("warm", "crossing")
for side, color in ((False, "tab:green"), (True, "tab:purple")):
    sel = [r for r in rs if late_side(r) == side]
    ax.loglog([max(r["cmp"]["warm"]["residual"], 1e-12) for r in sel], [max(abs(r["cmp"]["warm"]["dT"]), 1e-12) for r in sel],
              "o", color=color, ms=4.5, alpha=0.7, ls="none",
              label=f"search point {'late (t_r > t_o)' if side else 'admissible (t_r <= t_o)'} ({len(sel)})")
ax.plot([1e-9, 1e-3], [1e-9, 1e-3], color="0.5", lw=1, label="|dT| = residual")
ax.axvline(TOL, color="black", ls="--", lw=1)
ax.set_xlabel("search residual |t_o - t_r| at its catch [s]")
ax.set_ylabel("|T_NLP - T_search| [s] (ipopt, warm start)")
ax.set_title("crossing catches: the search's error is its tolerance", fontsize=10)
ax.legend(fontsize=8, loc="upper left")
plt.show()

for k in ("cold", "warm", "sqp"):
    ok = [r["cmp"][k] for r in runs if r["cmp"][k]["agree"] and r["cmp"][k]["search_found"]]
    dT = np.abs([c["dT"] for c in ok])
    print(f"{k:5s}: agreeing catches {len(ok):3d}, |dT| median {np.median(dT):.1e} s, max {dT.max():.1e} s; "
          f"|dq|max up to {max(c['dq'] for c in ok):.1e} rad; |ds| up to {1e3 * max(abs(c['ds']) for c in ok):.3f} mm")
worst = max(both("warm"), key=lambda r: abs(r["cmp"]["warm"]["dT"]))
print(f"largest |dT| (ipopt warm): {worst['sc'].name}, {worst['cmp']['warm']['reason']}")
waits = [abs(r["cmp"]["warm"]["dT"]) for r in both("warm", "waiting")]
print(f"waiting catches: {len(waits)}, |dT| up to {max(waits):.1e} s")
# where the (warm) NLP is later than the search by more than solver precision, the search's point is on the late side
later = [r for r in rs if r["cmp"]["warm"]["dT"] > 1e-8]
assert all(late_side(r) for r in later), [r["sc"].name for r in later if not late_side(r)]
assert all(abs(r["cmp"]["warm"]["dT"]) < 1e-6 for r in both("warm", "waiting"))

# %% [markdown]
# ## The disagreements
#
# Every scenario where a cold NLP and the search do not agree, with the reason `compare()` found.
# For each, the warm-started NLP is the referee: if, started at the search's catch, it converges
# there, the search's catch is a local optimum of the exact problem, feasible and no later than
# what the cold NLP found.

# %%
for k, label in (("cold", "endpoint ipopt cold"), ("sqp", "endpoint sqp-osqp cold")):
    bad = [r for r in runs if not r["cmp"][k]["agree"]]
    print(f"{label}: {len(bad)} of {len(runs)} disagree:", dict(Counter(r["cmp"][k]["kind"] for r in bad)))
    for r in bad:
        sc, c, w = r["sc"], r["cmp"][k], r["cmp"]["warm"]
        print(f"   {sc.name:17s} v {sc.conveyor.speed:.2f} m/s, swivel {sc.swivel:3s}, {c['mode']:8s}: {c['reason']}")
        if c["kind"] == "NLP later (local optimum)":
            # the NLP's own catch, checked directly: tool at the object, trapezoid in time, swivel rule kept
            nlp = r[k]
            dp = np.linalg.norm(sc.robot.tool_position(nlp.q_f) - sc.conveyor.grasp_pose(sc.object_position(nlp.catch_time)).translation)
            move = float(np.max(trapezoid_time(np.abs(nlp.q_f - sc.q0), sc.robot.v_max, sc.robot.a_max)))
            turn = swivel_of(sc, nlp.q_f)
            print(f"   {'':17s} its catch is valid too: tool {dp:.1e} m from the object, trapezoid {move:.4f} s <= "
                  f"T - t_now = {nlp.catch_time - sc.t_now:.4f} s, base turn {turn}: a catch, but not the earliest")
            assert dp < 1e-6 and move <= nlp.catch_time - sc.t_now + 1e-6 and (sc.swivel == "any" or turn in (sc.swivel, "none"))
        if r["sol"].found:
            print(f"   {'':17s} warm re-check: {'confirms the search, ' + w['reason'] if w['agree'] else w['reason']}")
    print()

explained = {"NLP later (local optimum)", "NLP locally infeasible", "NLP failed", "no catch"}
for r in runs:
    for k in ("cold", "sqp"):
        c = r["cmp"][k]
        # every disagreement is the NLP's (later local optimum, local infeasibility, no convergence)
        assert c["agree"] or c["kind"] in explained, (r["sc"].name, k, c["reason"])
        # and wherever the search has a catch, the warm-started NLP stands behind it
        assert c["agree"] or not r["sol"].found or r["cmp"]["warm"]["agree"], (r["sc"].name, k)

# %% [markdown]
# The cold ipopt disagreements on the arrival-time curves: the search's catch (star), where the cold
# NLP stopped (cross; for a failed solve, its last iterate from each start it tried) and
# the warm NLP's catch (circle). With a forced swivel direction, the base has to turn the long way
# round on one side of the point below its start: there $t_r$ jumps, or the long turn runs into the
# base joint's limit and the belt is unreachable, and the admissible region falls apart into pieces.
# The NLP's feasible set falls apart the same way, and a local solver started on the wrong piece
# stays there, or reports local infeasibility; the search scans the window from its start and
# brackets the first crossing.

# %%
bad = [r for r in runs if not r["cmp"]["cold"]["agree"] and r["sol"].found][:3]
if not bad:
    print("no cold ipopt disagreement in this batch")
else:
    fig, axes = plt.subplots(1, len(bad), figsize=(7.5 * len(bad), 5), squeeze=False)
    fig.subplots_adjust(left=0.05, right=0.98, bottom=0.25, wspace=0.2)
    for ax, r in zip(axes[0], bad):
        sc, sol, cold, warm = r["sc"], r["sol"], r["cold"], r["warm"]
        plot_arrival_curves(sc, sol, ax=ax, samples=300, label_catch=False)
        relabel_catch(ax)
        if cold.success:
            ax.plot([cold.s], [cold.catch_time], "X", color="tab:red", ms=12, mec="black", ls="none", zorder=6,
                    label=f"cold NLP ({cold.swivel}): T = {cold.catch_time:.3f} s")
        else:
            for it in cold.details["starts"]:
                ax.plot([it["s"]], [it["T"]], "X", color="tab:red", ms=12, mec="black", ls="none", zorder=6,
                        label=f"cold NLP stopped ({it['branch']}, {it['return_status']})")
        ax.plot([warm.s], [warm.catch_time], "o", mfc="none", mec="tab:red", mew=2, ms=14, ls="none", zorder=6,
                label=f"warm NLP: T = {warm.catch_time:.3f} s")
        ax.set_title(f"{sc.name}: swivel {sc.swivel}, belt {sc.conveyor.speed:.2f} m/s\nsearch T = {sol.catch_time:.3f} s at s = {sol.s:+.3f} m", fontsize=10)
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    plt.show()


# %% [markdown]
# ## The trajectory NLP: the discretisation gap
#
# On the first `N_TRAJ` scenarios, the trajectory NLP (ipopt, $N = 40$, warm-started) against the
# endpoint NLP's exact optimum, as a gap relative to the motion's duration,
# $(T_{traj} - T_{endpoint}) / (T_{endpoint} - t_{now})$. The piecewise-constant accelerations
# reproduce a triangular profile (accelerate, then brake, switching at half time, a node for even
# $N$) exactly, but a trapezoid's switches to and from its cruise at $v_{max}$ only if they fall on
# the grid. So the gap should be at solver precision when the slowest joint of the catch has a
# triangular profile, or when the catch waits at the window's start (its time is fixed by the
# object, not by the arm), and positive when the slowest joint cruises.

# %%
def profile(r):
    # Why the trajectory NLP can or cannot match the endpoint optimum exactly.
    sc, warm = r["sc"], r["warm"]
    if r["sol"].mode.value == "waiting":
        return "waiting"
    robot = sc.robot
    d = np.abs(np.asarray(warm.q_f) - sc.q0)
    j = int(np.argmax(trapezoid_time(d, robot.v_max, robot.a_max)))
    return "cruise" if d[j] > robot.v_max[j] ** 2 / robot.a_max[j] else "triangle"


for r in runs[:N_TRAJ]:
    r["traj"], r["times"]["trajectory ipopt"] = timed(solve_rendezvous, r["sc"], formulation="trajectory", solver="ipopt", N=40)
traj = [r for r in runs[:N_TRAJ] if r["sol"].found]
for r in traj:
    tr, ep = r["traj"], r["warm"]
    assert tr.success, (r["sc"].name, tr.message)
    r["gap"] = (tr.catch_time - ep.catch_time) / (ep.catch_time - r["sc"].t_now)
    r["profile"] = profile(r)
for r in runs[:N_TRAJ]:
    assert r["sol"].found or not r["traj"].success, r["sc"].name

fig, ax = plt.subplots(figsize=(8, 4.2))
bins = np.logspace(-14, -2, 49)
for kind, color in (("waiting", "tab:olive"), ("triangle", "tab:blue"), ("cruise", "tab:red")):
    g = [max(r["gap"], 1e-14) for r in traj if r["profile"] == kind]
    ax.hist(g, bins=bins, color=color, alpha=0.6, label=f"{kind} ({len(g)})")
ax.set_xscale("log")
ax.set_xlabel("(T_traj - T_endpoint) / (T_endpoint - t_now)   (values below 1e-14 in the first bin)")
ax.set_ylabel("scenarios")
ax.set_title(f"trajectory NLP (N = 40, ipopt) against the endpoint optimum, {len(traj)} catches")
ax.legend(title="slowest joint of the catch")
plt.show()

for kind in ("waiting", "triangle", "cruise"):
    g = np.array([r["gap"] for r in traj if r["profile"] == kind])
    if g.size:
        print(f"{kind:8s}: {g.size:2d} catches, relative gap {g.min():+.1e} .. {g.max():+.1e}")
assert all(r["gap"] > -1e-7 for r in traj), "the discretised problem cannot beat the exact one"
assert all(r["gap"] < 1e-6 for r in traj if r["profile"] != "cruise"), "triangles and waits are exact"
assert all(r["gap"] < 1e-2 for r in traj), "the N = 40 gap stays below 1% of the motion"
no_catch = [r for r in runs[:N_TRAJ] if not r["sol"].found]
print(f"no catch in {len(no_catch)} of them: trajectory NLP", dict(Counter(r["traj"].status.value for r in no_catch)))

# %% [markdown]
# sqp-osqp on the trajectory NLP is much slower than ipopt (see the solve times below), so it runs
# on the first `N_SQP_TRAJ` catches of the batch in mode `optimal` only, against ipopt's trajectory
# answer.

# %%
sqp_traj = [r for r in traj if r["sol"].mode.value == "optimal"][:N_SQP_TRAJ]
for r in sqp_traj:
    r["traj_sqp"], r["times"]["trajectory sqp-osqp"] = timed(solve_rendezvous, r["sc"], formulation="trajectory", solver="sqp-osqp", N=40)
    res = r["traj_sqp"]
    diff = (f"T - T_ipopt = {res.catch_time - r['traj'].catch_time:+.1e} s" if res.success else
            f"{res.status.value} ({res.return_status}), though ipopt catches at T = {r['traj'].catch_time:.4f} s: a local verdict")
    print(f"{r['sc'].name:17s} swivel {r['sc'].swivel:3s} {r['times']['trajectory sqp-osqp']:5.2f} s, {res.iterations:3d} iterations: {diff}")
ok = [r for r in sqp_traj if r["traj_sqp"].success]
print(f"sqp-osqp solved {len(ok)} of {len(sqp_traj)}")
assert all(abs(r["traj_sqp"].catch_time - r["traj"].catch_time) < T_TOL for r in ok)

# %% [markdown]
# ## Solve times
#
# Wall-clock time per call, one dot per scenario (blue: the search finds a catch, orange: it
# finds none), with the median. The search evaluates $t_r$ (IK and timing law, in numpy) a dozen
# times or so; each NLP call finds its start points and solves the NLP built once per robot (the
# first call of each formulation and back end also builds it). The dots near 0.05 ms are scenarios whose object has
# left the window before the robot starts: nothing to solve. The numbers depend on the machine; only
# their ratios mean much.

# %%
METHODS = ["search", "endpoint ipopt cold", "endpoint ipopt warm", "endpoint sqp-osqp cold", "trajectory ipopt", "trajectory sqp-osqp"]
fig, ax = plt.subplots(figsize=(13, 4.8))
fig.subplots_adjust(bottom=0.2)
jitter = np.random.default_rng(0)
print(f"{'':24s} {'calls':>5s} {'median':>9s} {'catch':>9s} {'no catch':>9s} {'max':>9s}")
for i, m in enumerate(METHODS):
    rs = [r for r in runs if m in r["times"]]
    t = np.array([r["times"][m] for r in rs]) * 1e3
    found = np.array([r["sol"].found for r in rs])
    x = i + jitter.uniform(-0.18, 0.18, t.size)
    ax.semilogy(x[found], t[found], "o", ms=3.5, color="tab:blue", alpha=0.6, label="catch" if i == 0 else None)
    ax.semilogy(x[~found], t[~found], "o", ms=3.5, color="tab:orange", alpha=0.45, label="no catch" if i == 0 else None)
    ax.plot([i - 0.3, i + 0.3], [np.median(t)] * 2, color="black", lw=2, label="median" if i == 0 else None)
    med = lambda v: f"{np.median(v):7.1f}ms" if v.size else f"{'-':>9s}"
    print(f"{m:24s} {t.size:5d} {med(t)} {med(t[found])} {med(t[~found])} {t.max():7.1f}ms")
ax.set_xticks(range(len(METHODS)), [m.replace(" ", "\n", 1) for m in METHODS])
ax.set_ylabel("wall-clock time per call [ms]")
ax.grid(True, which="both", axis="y", lw=0.3, alpha=0.5)
ax.legend(fontsize=8)
plt.show()
evals = [r["sol"].evaluations for r in runs if r["sol"].found]
print(f"search: {np.mean(evals):.1f} evaluations of t_r on average per catch (max {max(evals)})")

# %% [markdown]
# ## Offline verification of a planner's choice, at scale
#
# Before a plan is put into production (a new cell layout, new start poses, new belt speeds), its
# choices can be checked offline: `intercept.verify` (and `intercept verify` on the command line)
# plans each scenario with the default search, and checks the answer against two independent
# references, a dense scan of $t_r$ over the window (every allowed IK branch and swivel direction)
# and the endpoint NLP from a cold start (it never sees the planner's answer). Each record carries
# a verdict (agree / planner late / planner missed a catch / NLP failed / error) and the planner's
# regret, its catch time minus the earliest reference's; records stream to a JSON Lines file, a
# killed batch resumes, and the same call runs on local processes or a Dask cluster.

# %%
from intercept.verify import verify as verify_batch, verify_scenario

PRESETS = ["front-begin", "front-center", "front-end", "rear-center", "rear-center-cw", "rear-center-ccw", "too-fast"]
print(f"{'scenario':16s} {'verdict':10s} {'planner T [s]':>13s} {'scan T [s]':>10s} {'NLP T [s]':>10s} {'regret [s]':>11s}")
for name in PRESETS:
    rec = verify_scenario(Scenario.preset(name).to_dict())
    f = lambda x: "-" if not x or not x["found"] else f"{x['catch_time']:.4f}"  # noqa: E731
    reg = "-" if rec["regret"] is None else f"{rec['regret']:+.1e}"
    print(f"{name:16s} {rec['verdict']:10s} {f(rec['planner']):>13s} {f(rec['dense']):>10s} {f(rec['nlp']):>10s} {reg:>11s}")
    assert rec["verdict"] == "agree", rec

summary = verify_batch([sc.to_dict() for sc in batch], workers=2, progress=False)
print()
print(summary.text())
assert summary.counts["planner missed a catch"] == 0 and summary.counts["planner late"] == 0

# %% [markdown]
# ## One case in full: `rear-center`
#
# The tool starts behind the robot, the base can turn either way (Fig. 5(d)). Below: the arrival-time
# curves with the search's catch, the endpoint NLP's and the trajectory NLP's; then the trajectory
# NLP's joint positions, velocities and accelerations over time (dots: the $N = 40$ nodes; the
# accelerations are constant on each interval), with the limits dashed, next to the synchronised
# trapezoid that the search's timing law assigns to its joint target (thin lines).

# %%
sc = Scenario.preset("rear-center")
sol = plan(sc, method="improved", tol=TOL)
ep = solve_rendezvous(sc, formulation="endpoint", solver="ipopt", warm_start="cold")
tr = solve_rendezvous(sc, formulation="trajectory", solver="ipopt", N=40)
c = compare(sc, sol, ep)
assert c["agree"] and tr.success and tr.swivel == sol.swivel, (c["reason"], tr.message)
print(c["reason"])
print(f"search      T = {sol.catch_time:.5f} s, s = {sol.s:+.5f} m, swivel {sol.swivel}, {branch(sol.q)}")
print(f"endpoint    T = {ep.catch_time:.5f} s, s = {ep.s:+.5f} m, swivel {ep.swivel}, {branch(ep.q_f)}")
print(f"trajectory  T = {tr.catch_time:.5f} s, s = {tr.s:+.5f} m, swivel {tr.swivel}, {branch(tr.q_f)}, "
      f"|q_N - q_search|max = {np.max(np.abs(tr.q_f - sol.q)):.1e} rad")

fig, ax = plt.subplots(figsize=(9, 5))
plot_arrival_curves(sc, sol, ax=ax, curves=arrival_curves(sc, samples=300), label_catch=False)
relabel_catch(ax)
ax.plot([ep.s], [ep.catch_time], "X", color="tab:red", mec="black", ms=11, ls="none", zorder=6, label=f"endpoint NLP (cold), T = {ep.catch_time:.4f} s")
ax.plot([tr.s], [tr.catch_time], "o", mfc="none", mec="tab:red", mew=2, ms=15, ls="none", zorder=6, label=f"trajectory NLP (N = 40), T = {tr.catch_time:.4f} s")
ax.set_title(f"rear-center: search T = {sol.catch_time:.4f} s at s = {sol.s:+.4f} m ({sol.swivel})")
ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
fig.subplots_adjust(right=0.62)
plt.show()

# %%
robot, traj_ = sc.robot, tr.trajectory
t, q, qd, qdd = traj_["t"], traj_["q"], traj_["qdot"], traj_["qddot"]
assert np.all(np.abs(qd) <= robot.v_max + 1e-7) and np.all(np.abs(qdd) <= robot.a_max + 1e-7)
assert np.all(q >= robot.q_lower - 1e-9) and np.all(q <= robot.q_upper + 1e-9)
assert np.allclose(qd[0], 0) and np.allclose(qd[-1], 0, atol=1e-7) and np.allclose(q[0], sc.q0)

# the search's synchronised trapezoid to its joint target, sampled finely
M = 400
dur = sol.robot_arrival - sc.t_now
q_s, qd_s, qdd_s = trapezoid_guess(sc.q0, sol.q, dur, robot.v_max, robot.a_max, M)
t_s = sc.t_now + np.linspace(0.0, dur, M + 1)

colors = plt.cm.tab10(np.arange(robot.nq))
fig, axes = plt.subplots(1, 3, figsize=(19, 5.2))
fig.subplots_adjust(left=0.05, right=0.98, bottom=0.22, wspace=0.25)
for j in range(robot.nq):
    lab = f"q{j + 1}"
    axes[0].plot(t, q[:, j], "-o", ms=2.5, color=colors[j], label=lab)
    axes[0].plot(t_s, q_s[:, j], color=colors[j], lw=0.8, alpha=0.6)
    axes[1].plot(t, qd[:, j], "-o", ms=2.5, color=colors[j], label=lab)
    axes[1].plot(t_s, qd_s[:, j], color=colors[j], lw=0.8, alpha=0.6)
    axes[2].step(t, np.append(qdd[:, j], qdd[-1, j]), where="post", color=colors[j], label=lab)
for ax, lim, name, unit in ((axes[0], (robot.q_lower, robot.q_upper), "joint position", "rad"),
                            (axes[1], (-robot.v_max, robot.v_max), "joint velocity", "rad/s"),
                            (axes[2], (-robot.a_max, robot.a_max), "joint acceleration", "rad/s^2")):
    for v in np.unique(np.concatenate(lim)):
        ax.axhline(v, color="0.3", ls="--", lw=1)
    ax.axvline(tr.catch_time, color="tab:red", ls=":", lw=1.2)
    ax.set_title(f"{name}: trajectory NLP (N = 40), limits dashed", fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{name} [{unit}]")
    ax.grid(True, lw=0.3, alpha=0.5)
axes[0].legend(loc="upper center", bbox_to_anchor=(1.7, -0.12), ncol=robot.nq, fontsize=9, frameon=False)
plt.show()

slow = int(np.argmax(trapezoid_time(np.abs(sol.q - sc.q0), robot.v_max, robot.a_max)))
peak = np.max(np.abs(qd[:, slow]))
print(f"slowest joint q{slow + 1}: peak |qdot| {peak:.3f} of {robot.v_max[slow]:.3f} rad/s "
      f"({'cruise' if peak > robot.v_max[slow] - 1e-6 else 'no cruise'})")
a = np.abs(qdd[:, slow])
partial = np.flatnonzero((a > 1e-3) & (a < robot.a_max[slow] - 1e-3))
print(f"q{slow + 1}: intervals with an acceleration strictly between 0 and its limit {robot.a_max[slow]:g} rad/s^2 "
      f"(a switch of the exact trapezoid falls inside them): "
      + ", ".join(f"[{t[k]:.3f}, {t[k + 1]:.3f}] s at {qdd[k, slow]:+.2f}" for k in partial))

# %% [markdown]
# The gap of the trajectory NLP on this case shrinks as the grid gets finer:

# %%
print(f"{'N':>4s} {'T_traj [s]':>11s} {'T_traj - T_endpoint [s]':>24s} {'time [s]':>9s}")
gaps = []
for n in (10, 20, 40, 80):
    res, dt = timed(solve_rendezvous, sc, formulation="trajectory", solver="ipopt", N=n)
    assert res.success, res.message
    gaps.append(res.catch_time - ep.catch_time)
    print(f"{n:4d} {res.catch_time:11.6f} {gaps[-1]:24.2e} {dt:9.2f}")
assert all(g > -1e-7 for g in gaps) and gaps[-1] <= gaps[0]
