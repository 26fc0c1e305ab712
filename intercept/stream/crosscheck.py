"""The ``cycle`` policy's catch point checked by the two-phase NLP
(:func:`intercept.optim.cycle.solve_cycle`): offline verification of the planner's choice.

For one object and a start from the place at rest, the pick model's cycle-optimal catch
(:meth:`~intercept.models.pick.PickModel.refine`, rule ``"cycle"``) is compared with the NLP's
least cycle end, solved from that catch (a local check: the NLP must not improve on it) and from
the best grid catch of every other curve (IK configuration and base direction: does another
curve end sooner?).
"""

from __future__ import annotations

import numpy as np

__all__ = ["cross_check", "AGREE_TOL"]

#: [s] the NLP may end the cycle this much sooner and still agree (it may end it later: the
#: trajectory NLP's piecewise-constant accelerations are a little slower than the exact motions).
AGREE_TOL = 1e-3


def _phase_guess(law, q_from, v_from, q_to, v_to, duration: float, N: int):
    """Node samples of the law's motion from ``(q_from, v_from)`` to ``(q_to, v_to)`` stretched
    over ``duration`` [s] (its time-optimal one, time-scaled where shorter)."""
    traj = law.trajectory_to_state(q_from, q_to, v_to, v_from)
    t = np.linspace(0.0, traj.duration, N + 1)
    Q = np.array([traj.at_time(float(x))[0] for x in t])
    scale = traj.duration / duration if duration > 0 else 1.0
    V = np.array([traj.at_time(float(x))[1] for x in t]) * scale
    U = np.diff(V, axis=0) / (duration / N)
    return Q, V, U


def cross_check(scenario, obj=None, t_start: float | None = None, N: int = 30) -> dict:
    """Compare the cycle policy's catch of ``obj`` (default: the scenario's object) from the
    place at rest at ``t_start`` (default ``t_now``) with the NLP's.

    Returns:
        A dict: ``model`` (``s``, ``catch_time``, ``cycle_end``, ``curve``), ``nlp`` (the best
        NLP answer: the same keys, ``starts``, ``solved``), ``nlp_warm`` (from the model's
        catch), ``difference`` (NLP minus model cycle end [s]) and ``relative`` (over the cycle's
        length), ``agree`` (the NLP finds no cycle ending sooner by more than
        :data:`AGREE_TOL`).
    """
    from intercept.models.conveyor import ConveyedObject
    from intercept.optim.cycle import solve_cycle

    from intercept.models.pick import PickModel

    from .engine import ModelCache

    obj = scenario.obj if obj is None else obj
    t0 = float(scenario.t_now if t_start is None else t_start)
    # the whole grid (no detection point): t_start may come before the object's detection
    release = scenario.cell.release_time if scenario.cell is not None else 0.0
    m = PickModel(ModelCache(scenario).start_scenario("place", obj), scenario.place, release)
    sc = m.scenario.replace(obj=ConveyedObject(obj.s_detect, obj.t_detect))
    c2 = obj.t_detect - obj.s_detect / sc.conveyor.speed
    row = m.best_row(c2, t0, "cycle")
    if row is None:
        return {"model": None, "nlp": None, "agree": None, "difference": None}
    pick = m.refine(row, c2, t0, "cycle")
    hold = sc.grasp_hold
    model = {"s": pick.s, "catch_time": pick.s / sc.conveyor.speed + c2, "curve": list(pick.key)}
    model["cycle_end"] = model["catch_time"] + hold + pick.carry
    kind = "trajectory" if sc.catch == "velocity-matched" else "endpoint"
    law = m.law
    starts = [(pick, "model")]
    tau = t0 - c2
    for key in {(int(a), int(b)) for a, b in zip(m.labels, m.dcodes)}:
        sel = np.nonzero((m.labels == key[0]) & (m.dcodes == key[1]) & (m.g >= tau))[0]
        if len(sel):
            r = int(sel[np.argmin(m.f[sel])])
            if r != row:
                starts.append((m.point(r), "grid"))
    results = []
    for p, origin in starts:
        T = p.s / sc.conveyor.speed + c2
        guess = {"T": T, "q_c": p.q, "T_c": p.carry}
        if kind == "trajectory":
            from intercept.models.tracking import tracking_state

            st = tracking_state(sc.robot, sc.conveyor, p.q)
            if st is None or p.q_hold is None:
                continue
            Qa, Va, Ua = _phase_guess(law, m.place, None, p.q, st[0], T - t0, N)
            Qb, Vb, Ub = _phase_guess(law, p.q_hold, p.qd_hold, m.place, np.zeros(len(m.place)), p.carry, N)
            guess.update(Qa=Qa, Va=Va, Ua=Ua, Qb=Qb, Vb=Vb, Ub=Ub)
        res = solve_cycle(sc, m.place, t0, guess, kind=kind, N=N, label=p.key[0],
                          direction=p.key[1] if p.key[1] in ("cw", "ccw") else None)
        results.append((origin, p, res))
    solved = [(o, p, r) for o, p, r in results if r.success]
    warm = next((r for o, _, r in results if o == "model"), None)
    out = {"model": model, "nlp_warm": _summary(warm), "starts": len(results), "solved": len(solved)}
    if not solved:
        out.update(nlp=None, difference=None, agree=None)
        return out
    o, p, best = min(solved, key=lambda x: x[2].cycle_end)
    out["nlp"] = {**_summary(best), "curve": list(p.key), "start": o}
    d = best.cycle_end - model["cycle_end"]
    span = model["cycle_end"] - t0
    out["difference"] = d
    out["relative"] = d / span if span > 0 else None
    out["agree"] = bool(d >= -AGREE_TOL)  # the NLP finds no cycle ending sooner
    return out


def _summary(res) -> dict | None:
    if res is None:
        return None
    return {"success": res.success, "status": res.return_status, "s": res.s, "catch_time": res.catch_time,
            "cycle_end": res.cycle_end, "iterations": res.iterations, "solve_time_s": res.solve_time_s,
            "violation": res.violation, "carry_time": res.carry_time}

