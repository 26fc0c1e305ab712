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
# # A pick-and-place cell on a stream of objects: throughput per policy
#
# The paper plans the catch of one object. A cell catches a stream: after each catch the robot
# carries the object to its place, releases it and comes back, while further objects pass; those
# it cannot reach in time are lost. `intercept.stream.simulate` runs such a cell with the exact
# minimum-time catch of the real arm model (every approach, hold and carry at the timing law's
# minimum time), under four rules for which object to take next:
#
# * `fifo`: the most downstream object (industrial queue rules), at its earliest catch;
# * `spt`: the object that can be caught first, at its earliest catch;
# * `cycle`: the object whose whole cycle ends first, at the catch point that ends it first;
# * `optimal`: the exact sequence over the visible objects (up to `horizon`) that picks the most,
#   then ends first, re-planned at every decision.
#
# This notebook draws one run as a space-time diagram and the picked fraction and picks per
# minute against the arrival rate, per policy, for both shipped robots and both catch rules. It
# is kept small (a few hundred objects in all, three lanes across the belt so each start state
# has three object classes): `benchmarks/bench_stream.py` is the study at scale.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from intercept import Scenario
from intercept.models.conveyor import ConveyedObject
from intercept.plotting.stream import plot_stream
from intercept.stream import POLICIES, ModelCache, poisson_arrivals, simulate

ROOT = Path.cwd().parent if Path.cwd().name == "notebooks" else Path.cwd()
CELLS = {
    "ur5 (front-center)": (Scenario.preset("front-center"), 0.12),
    "irb120 (irb120-belt)": (Scenario.from_file(ROOT / "examples" / "irb120-belt.json"), 0.08),
}
RULES = {"at rest": ("at-rest", 0.0), "velocity-matched, hold 0.2 s": ("velocity-matched", 0.2)}
COLOURS = {"fifo": "tab:red", "spt": "tab:orange", "cycle": "tab:blue", "optimal": "tab:green"}


def lanes(objects, width, seed=0):
    """The objects moved onto three lanes across the belt (offsets -width, 0, +width [m])."""
    rng = np.random.default_rng(seed)
    return [ConveyedObject(o.s_detect, o.t_detect, float(rng.choice([-width, 0.0, width])), 0.0, o.id) for o in objects]


def cell(name, rule):
    sc, width = CELLS[name]
    catch, hold = RULES[rule]
    return (sc if catch == "at-rest" else sc.replace(catch=catch, grasp_hold=hold)), width


# %% [markdown]
# ## One run
#
# The UR5 cell at rest, Poisson arrivals at 2 objects/s on three lanes, the `cycle` policy. Each
# object is a line on the belt coordinate from its detection; a picked one ends at its catch, a
# lost one runs on (red) until the robot, free again, finds no admissible catch left for it. The
# strip below is what the robot did.

# %%
sc, width = cell("ur5 (front-center)", "at rest")
objects = lanes(poisson_arrivals(sc, rate=2.0, count=40, seed=3), width)
run = simulate(sc, objects, policy="cycle")
fig, ax = plt.subplots(figsize=(12, 5))
plot_stream(run, ax=ax, t_range=(0, 12))
plt.show()
s = run.summary
print(f"picked {s['picked']} of {s['objects']}, {s['picks_per_min']:.1f} picks/min, busy {100 * s['utilisation']:.0f} %, "
      f"decision p50 {s['decision_time_ms']['p50']:.2f} ms")

# %% [markdown]
# ## Throughput against the arrival rate
#
# Per cell the saturation rate $\mu$ is measured first: the `cycle` policy's picks per second when
# objects never run out. Then Poisson arrivals at $0.25\mu$ to $2\mu$, the same arrivals for every
# policy (and the pick models shared: one per start state and lane).

# %%
FACTORS = (0.25, 0.5, 1.0, 1.5, 2.0)
COUNT = {"at rest": 200, "velocity-matched, hold 0.2 s": 100}
results = {}
for name in CELLS:
    for rule in RULES:
        sc, width = cell(name, rule)
        cache = ModelCache(sc)
        heavy = lanes(poisson_arrivals(sc, rate=6.0, count=40, seed=99), width)
        picks = simulate(sc, heavy, policy="cycle", cache=cache).picks
        mu = (len(picks) - 1) / (picks[-1]["release_end"] - picks[0]["approach_start"])
        rows = []
        for f in FACTORS:
            objs = lanes(poisson_arrivals(sc, rate=f * mu, count=COUNT[rule], seed=1), width, seed=1)
            rows.append({p: simulate(sc, objs, policy=p, horizon=8, cache=cache).summary for p in POLICIES})
        results[name, rule] = (mu, rows)
        print(f"{name:22s} {rule:30s} mu = {mu:.2f} objects/s ({60 * mu:.0f} picks/min)")

# %%
fig, axes = plt.subplots(2, 4, figsize=(18, 7.5), sharex=True)
for j, ((name, rule), (mu, rows)) in enumerate(results.items()):
    for p in POLICIES:
        x = [f * mu for f in FACTORS]
        axes[0, j].plot(x, [r[p]["picked_fraction"] for r in rows], "o-", color=COLOURS[p], label=p)
        axes[1, j].plot(x, [r[p]["picks_per_min"] for r in rows], "o-", color=COLOURS[p], label=p)
    axes[1, j].axhline(60 * mu, color="0.5", ls="--", lw=0.8, label="saturation")
    axes[0, j].set_title(f"{name}\n{rule}", fontsize=10)
    axes[1, j].set_xlabel("arrival rate [objects/s]")
    for ax in axes[:, j]:
        ax.grid(alpha=0.3)
axes[0, 0].set_ylabel("picked fraction")
axes[1, 0].set_ylabel("picks / min")
axes[0, 0].legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# What the curves say (at this notebook's small sizes; the benchmark's larger runs agree): below
# saturation nearly every object is caught whatever the rule; the losses there are objects that
# arrive in a burst while the robot is busy. Above it `fifo` loses the most: the most downstream
# object is the one that needs the longest catch. `spt` and `cycle` take the objects the robot
# can finish soonest; `cycle` also moves each catch to where the whole cycle ends first. The exact
# sequence (`optimal`) seldom beats `cycle` here: every cycle starts from the place, and taking the
# object whose cycle ends first loses a pick only where it lets another object's window close
# during its cycle while the other order would have fitted both; at 0.8 m/s the windows are
# crossed in about one cycle, too short for that.

# %%
for (name, rule), (mu, rows) in results.items():
    top = rows[FACTORS.index(1.5)]
    gains = {p: 100 * (top[p]["picked"] / top["fifo"]["picked"] - 1) for p in ("spt", "cycle", "optimal")}
    print(f"{name:22s} {rule:30s} at 1.5 mu: " + ", ".join(f"{p} {g:+.1f} %" for p, g in gains.items()) + " picks over fifo")

# %% [markdown]
# ## Where sequencing pays: a slow belt
#
# On a belt at 0.2 m/s the UR5's window (0.8 m) holds several cycles, and with grasp yaws spread
# over +-pi/2 the cycles differ between objects: now taking the object whose cycle ends first can
# cost a pick, and the exact sequence gains (`benchmarks/bench_stream.py --speed 0.2 --yaw-spread
# 3.14159` is the study at scale; `benchmarks/sequencing_pairs.py` counts the pattern).

# %%
import dataclasses

base = Scenario.preset("front-center")
slow = base.replace(conveyor=dataclasses.replace(base.conveyor, speed=0.2))
cache = ModelCache(slow, size=1000)
rates = (0.6, 1.2, 1.8)
slow_rows = []
for rate in rates:
    objs = poisson_arrivals(slow, rate=rate, count=150, seed=4, offset_spread=0.3, yaw_spread=np.pi)
    slow_rows.append({p: simulate(slow, objs, policy=p, horizon=8, cache=cache).summary for p in POLICIES})
fig, ax = plt.subplots(figsize=(6, 4))
for p in POLICIES:
    ax.plot(rates, [r[p]["picked_fraction"] for r in slow_rows], "o-", color=COLOURS[p], label=p)
ax.set_xlabel("arrival rate [objects/s]")
ax.set_ylabel("picked fraction")
ax.set_title("ur5 (front-center) at rest, belt 0.2 m/s, yaws within +-pi/2", fontsize=10)
ax.grid(alpha=0.3)
ax.legend(fontsize=8)
plt.show()
for rate, r in zip(rates, slow_rows):
    print(f"{rate:.1f} objects/s: " + ", ".join(f"{p} {r[p]['picked']}" for p in POLICIES) + " picked of 150")
