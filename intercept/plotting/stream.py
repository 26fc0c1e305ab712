"""A stream run as a space-time diagram: belt coordinate against time.

Every object is a line ``s(t) = s_detect + v (t - t_detect)`` from its detection: a picked one
ends at its catch (a dot), a lost one runs on in another colour until it leaves the tracking
window (a cross where the robot gave it up). The tracking window is the shaded band; under it a
strip shows what the robot did (approach, wait, hold, carry, release) over time.
"""

from __future__ import annotations

from intercept.exceptions import InvalidInput

from ._common import _agg_figure, _output_path, _save

__all__ = ["plot_stream", "save_stream_plot"]

_C_PICKED = "tab:blue"
_C_LOST = "tab:red"
_C_PHASE = {"approach": "tab:blue", "wait": "0.6", "hold": "tab:green", "carry": "tab:orange", "release": "tab:purple",
            "home": "0.3"}


def plot_stream(result, *, ax=None, t_range: tuple | None = None):
    """Draw ``result`` (a :class:`~intercept.stream.result.StreamResult`) on ``ax`` (a new
    Figure's if None); ``t_range``: the time interval [s] drawn (default: the whole run).
    Returns the Axes."""
    sc = result.scenario
    conv = sc.conveyor
    v = conv.speed
    recs = result.records
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(11, 5.5), dpi=110)
        ax = fig.subplots()
    ends = [r.get("release_end", r["t_detect"]) for r in recs] + [r["t_detect"] + (conv.s_max - r["s_detect"]) / v for r in recs]
    t0 = float(sc.t_now) if t_range is None else float(t_range[0])
    t1 = (max(ends) if ends else t0 + 1.0) if t_range is None else float(t_range[1])
    if not t1 > t0:
        raise InvalidInput(f"t_range = {t_range!r}: give (t0, t1) with t0 < t1 in s")
    s_lo = min([conv.s_min] + [r["s_detect"] for r in recs]) - 0.05
    s_hi = conv.s_max + 0.05
    ax.axhspan(conv.s_min, conv.s_max, color="0.9", lw=0, zorder=0, label="tracking window")
    picked_x, picked_y, lost_x, lost_y = [], [], [], []
    for r in recs:
        ta = r["t_detect"]
        if r["status"] == "picked":
            tb = r["catch_time"]
            colour = _C_PICKED
            picked_x.append(tb)
            picked_y.append(r["s"])
        else:
            tb = ta + (conv.s_max - r["s_detect"]) / v
            colour = _C_LOST
            lost_x.append(r["lost_at"])
            lost_y.append(r["s_detect"] + v * (r["lost_at"] - ta))
        if tb < t0 or ta > t1:
            continue
        a, b = max(ta, t0), min(tb, t1)
        ax.plot([a, b], [r["s_detect"] + v * (a - ta), r["s_detect"] + v * (b - ta)], color=colour, lw=0.9,
                alpha=0.8 if r["status"] == "picked" else 0.6)
    ax.plot(picked_x, picked_y, "o", color=_C_PICKED, ms=3.5, label=f"picked ({len(picked_x)})")
    ax.plot(lost_x, lost_y, "x", color=_C_LOST, ms=4, label=f"lost ({len(lost_x)})")
    # the robot's phases as a strip below the belt
    strip = s_lo - 0.06 * (s_hi - s_lo)
    h = 0.05 * (s_hi - s_lo)
    seen = set()
    spans = []
    if result.home is not None:
        spans.append((result.home[0], result.home[1], "home"))
    for r in recs:
        if r["status"] != "picked":
            continue
        spans += [(r["approach_start"], r["arrival"], "approach"), (r["arrival"], r["catch_time"], "wait"),
                  (r["catch_time"], r["grasp_end"], "hold"), (r["grasp_end"], r["carry_end"], "carry"),
                  (r["carry_end"], r["release_end"], "release")]
    for a, b, ph in spans:
        if b <= a or b < t0 or a > t1:
            continue
        ax.broken_barh([(a, b - a)], (strip - h / 2, h), color=_C_PHASE[ph], lw=0,
                       label=None if ph in seen else f"robot: {ph}")
        seen.add(ph)
    ax.set_xlim(t0, t1)
    ax.set_ylim(strip - h, s_hi)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("belt coordinate s [m]")
    s = result.summary
    ax.set_title(f"{sc.name}: policy {s['policy']}, {s['picked']} of {s['objects']} picked "
                 f"({100 * s['picked_fraction']:.0f} %), {s['picks_per_min']:.1f} picks/min")
    ax.legend(loc="upper left", fontsize=7, ncol=2, framealpha=0.9)
    return ax


def save_stream_plot(result, path, *, t_range: tuple | None = None):
    """:func:`plot_stream` written to ``path`` (png, svg, pdf, ...) without pyplot. Returns the path."""
    out = _output_path(path)
    fig = _agg_figure(figsize=(11, 5.5), dpi=110)
    plot_stream(result, ax=fig.subplots(), t_range=t_range)
    _save(fig, out)
    return out

