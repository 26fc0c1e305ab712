"""A cell's whole cycle as one NLP: approach and carry, the catch point free, the cycle end least.

The offline cross-check of the ``cycle`` policy's catch point (:mod:`intercept.stream`): from the
place at rest at ``t_start``, catch the object at ``s(T) = s_detect + v (T - t_detect)`` and carry
it back to the place at rest; minimise the end of the carry ``T + hold + T_c``.

``endpoint`` (the at-rest rule; exact for the trapezoid law, as :mod:`.endpoint` is for the
catch): variables ``x = [T, q_c, T_c]``,

    minimise    T + T_c
    subject to  tool pose at q_c = grasp pose at s(T)  (position, rotation; trace >= 1)
                |q_c - q_place| <= D(T - t_start)     approach: the trapezoid's reach per joint
                |q_c - q_place| <= D(T_c)             carry (the same reach: rest to rest)
                branch flags of q_c on the start curve's signs (analytic IK arms)
                s_lo <= s(T) <= s_hi, T >= t_start, q_c within the limits, base on its side

``trajectory`` (the velocity-matched rule with a hold; second-order motions, as the trapezoid
law's state-to-state timing): direct multiple shooting of both phases with ``N`` intervals each
(piecewise-constant accelerations), the approach from the place at rest to ``(q_c, qd_c)`` with
the tool at the grasp pose moving with the belt, the hold's end ``(q_h, qd_h)`` on the grasp pose
of ``s(T) + v hold`` moving with the belt and no farther from ``q_c`` than the hold can take
each joint (``v_max hold``: the same configuration), the carry from it to the place at rest;
bounds on ``q``, ``qd``, ``qdd`` at every node. (The hold between the two grasp states is not transcribed:
the answer's hold is checked by the caller.)

Built once per robot and kind (and ``N``), the problem's numbers as parameters; Ipopt.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from intercept.exceptions import InvalidInput

__all__ = ["CycleNLPResult", "solve_cycle", "KINDS"]

KINDS = ("endpoint", "trajectory")
_BUILT: dict = {}
_LOCK = threading.Lock()


@dataclass(frozen=True)
class CycleNLPResult:
    """The NLP's cycle: ``success``, Ipopt's ``return_status``, the catch ``s`` [m] at
    ``catch_time`` [s] with ``q_c`` [rad], the carry's duration ``carry_time`` [s] and the
    ``cycle_end`` [s] (catch + hold + carry), ``iterations``, ``solve_time_s``, the largest
    constraint violation; for ``trajectory`` the node states of both phases in ``details``."""

    success: bool
    return_status: str
    s: float | None
    catch_time: float | None
    q_c: np.ndarray | None
    carry_time: float | None
    cycle_end: float | None
    iterations: int
    solve_time_s: float
    violation: float
    details: dict = field(default_factory=dict)


def _symbols(ca, n):
    p = ca.SX.sym("p", 3 * n + 20)
    i = [0]

    def take(k):
        out = p[i[0]:i[0] + k]
        i[0] += k
        return out

    names = ("q_place", "t_start", "c", "d", "speed", "s_detect", "t_detect", "R", "v_max", "a_max", "hold")
    sizes = (n, 1, 3, 3, 1, 1, 1, 9, n, n, 1)
    par = {k: take(m) for k, m in zip(names, sizes)}
    par["R"] = ca.reshape(par["R"], 3, 3)
    return p, par


def _params(sc, place, t_start: float) -> np.ndarray:
    conv, robot = sc.conveyor, sc.robot
    c = np.asarray(conv.origin, dtype=float) + np.array([0.0, 0.0, conv.grasp_height])
    R = conv.grasp_pose(0.0).rotation
    return np.concatenate([np.asarray(place, dtype=float), [t_start], c, conv.direction,
                           [conv.speed, sc.obj.s_detect, sc.obj.t_detect], np.asarray(R).reshape(-1, order="F"),
                           robot.v_max, robot.a_max, [sc.grasp_hold]])


def _tool_twist(ca, fk, q, qd):
    """The tool's linear and angular velocity at ``(q, qd)`` (world frame), from the FK."""
    p, R = fk(q)
    lin = ca.mtimes(ca.jacobian(p, q), qd)
    Rdot = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(R), q), qd), 3, 3)
    W = ca.mtimes(Rdot, R.T)
    return lin, ca.vertcat(W[2, 1], W[0, 2], W[1, 0])


def _build(robot, kind: str, N: int):
    import casadi as ca

    from intercept.models.timing import trapezoid_reach_casadi

    from .kinematics import branch_flags, rotation_error, tool_fk

    n = robot.nq
    fk = tool_fk(robot)
    p, par = _symbols(ca, n)
    T = ca.SX.sym("T")
    Tc = ca.SX.sym("Tc")
    qc = ca.SX.sym("q_c", n)
    s = par["s_detect"] + par["speed"] * (T - par["t_detect"])
    pc, Rc = fk(qc)
    e_rot, tr = rotation_error(Rc, par["R"])
    rows = [pc - (par["c"] + s * par["d"]), e_rot, tr]  # 3 + 3 + 1
    kinds = ["eq"] * 6 + ["trace"]
    flags = None
    if robot.analytic_ik is not None:
        flags = branch_flags(ca, robot.analytic_ik.flag_terms(), qc, par["R"], par["c"] + s * par["d"])
    x_parts = [T, qc, Tc]
    if kind == "endpoint":
        dq = qc - par["q_place"]
        ra, rc = trapezoid_reach_casadi(T - par["t_start"], par["v_max"], par["a_max"]), trapezoid_reach_casadi(Tc, par["v_max"], par["a_max"])
        rows += [ra - dq, ra + dq, rc - dq, rc + dq]
        kinds += ["pos"] * (4 * n)
        extra = {}
    else:
        twist_v = par["d"] * par["speed"]
        h_a, h_c = (T - par["t_start"]) / N, Tc / N
        Qa = ca.SX.sym("Qa", n, N + 1)
        Va = ca.SX.sym("Va", n, N + 1)
        Ua = ca.SX.sym("Ua", n, N)
        Qb = ca.SX.sym("Qb", n, N + 1)
        Vb = ca.SX.sym("Vb", n, N + 1)
        Ub = ca.SX.sym("Ub", n, N)
        for Q, V, U, h in ((Qa, Va, Ua, h_a), (Qb, Vb, Ub, h_c)):
            for k in range(N):
                rows += [Q[:, k + 1] - (Q[:, k] + h * V[:, k] + 0.5 * h * h * U[:, k]), V[:, k + 1] - (V[:, k] + h * U[:, k])]
                kinds += ["eq"] * (2 * n)
        # approach: from the place at rest to the catch state; carry: from the hold's end to the place at rest
        lin_c, ang_c = _tool_twist(ca, fk, Qa[:, N], Va[:, N])
        qh = Qb[:, 0]
        ph, Rh = fk(qh)
        eh, trh = rotation_error(Rh, par["R"])
        s_h = s + par["speed"] * par["hold"]
        lin_h, ang_h = _tool_twist(ca, fk, qh, Vb[:, 0])
        rows += [Qa[:, 0] - par["q_place"], Va[:, 0], Qa[:, N] - qc, lin_c - twist_v, ang_c,
                 ph - (par["c"] + s_h * par["d"]), eh, trh, lin_h - twist_v, ang_h,
                 Qb[:, N] - par["q_place"], Vb[:, N],
                 par["v_max"] * par["hold"] - (qh - qc), par["v_max"] * par["hold"] + (qh - qc)]
        kinds += ["eq"] * (3 * n + 6 + 6) + ["trace"] + ["eq"] * 6 + ["eq"] * (2 * n) + ["pos"] * (2 * n)
        x_parts += [ca.vec(Qa), ca.vec(Va), ca.vec(Ua), ca.vec(Qb), ca.vec(Vb), ca.vec(Ub)]
        extra = {"N": N}
    if flags is not None:
        rows.append(flags)
        kinds += ["flag"] * 3
    g = ca.vertcat(*rows)
    x = ca.vertcat(*x_parts)
    solver = ca.nlpsol("cycle", "ipopt", {"x": x, "p": p, "f": T + Tc, "g": g},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                        "ipopt.constr_viol_tol": 1e-9, "ipopt.max_iter": 500, "ipopt.mu_strategy": "adaptive"})
    g_fun = ca.Function("g", [x, p], [g])
    return {"solver": solver, "kinds": kinds, "n": n, "nx": int(x.shape[0]), "g": g_fun, **extra}


def _get(robot, kind: str, N: int):
    from .kinematics import robot_key

    key = (robot_key(robot), kind, N if kind == "trajectory" else 0, robot.analytic_ik is not None)
    with _LOCK:
        hit = _BUILT.get(key)
        if hit is None:
            hit = _BUILT[key] = _build(robot, kind, N)
            while len(_BUILT) > 8:
                _BUILT.pop(next(iter(_BUILT)))
    return hit


def _g_bounds(built, label):
    lbg, ubg = [], []
    f = 0
    for k in built["kinds"]:
        if k == "eq":
            lbg.append(0.0), ubg.append(0.0)
        elif k == "trace":
            lbg.append(1.0), ubg.append(math.inf)
        elif k == "pos":
            lbg.append(0.0), ubg.append(math.inf)
        else:  # a branch flag: the label's sign (free without one)
            bit = (4, 2, 1)[f]
            f += 1
            if label is None or label < 0:
                lbg.append(-math.inf), ubg.append(math.inf)
            elif label & bit:
                lbg.append(-math.inf), ubg.append(0.0)
            else:
                lbg.append(0.0), ubg.append(math.inf)
    return np.array(lbg), np.array(ubg)


def solve_cycle(scenario, place, t_start: float, guess: dict, *, kind: str | None = None, N: int = 30,
                label: int | None = None, direction: str | None = None) -> CycleNLPResult:
    """The least cycle end of ``scenario``'s object (its conveyor the object's grasp line) from
    ``place`` at rest at ``t_start`` [s], from ``guess`` (``T``, ``q_c``, ``T_c``; for
    ``trajectory`` optionally the phases' node arrays ``Qa, Va, Ua, Qb, Vb, Ub``).

    Args:
        kind: "endpoint" (at rest, the trapezoid law) or "trajectory" (velocity-matched);
            default from the scenario's catch rule.
        label: keep ``q_c`` on this IK branch's flags (None: free).
        direction: "cw"/"ccw": the base target on that side of the place's base angle.

    Raises:
        InvalidInput: a kind that does not fit the scenario (the endpoint NLP models the
            at-rest rule under the trapezoid law; both model the trapezoid law's limits).
    """
    kind = kind or ("trajectory" if scenario.catch == "velocity-matched" else "endpoint")
    if kind not in KINDS:
        raise InvalidInput(f"kind = {kind!r}; expected one of {', '.join(KINDS)}")
    if scenario.timing != "trapezoid":
        raise InvalidInput("the cycle NLP models the trapezoid law's limits (no jerk): use timing 'trapezoid'")
    if kind == "endpoint" and scenario.catch != "at-rest":
        raise InvalidInput("the endpoint cycle NLP arrives at rest: use kind 'trajectory' for a velocity-matched catch")
    robot, conv = scenario.robot, scenario.conveyor
    n = robot.nq
    built = _get(robot, kind, N)
    place = np.asarray(place, dtype=float)
    p = _params(scenario, place, t_start)
    hold = scenario.grasp_hold
    s_hi = conv.s_max - conv.speed * hold
    obj = scenario.obj
    T_lo = max(t_start, obj.t_detect + (conv.s_min - obj.s_detect) / conv.speed)
    T_hi = obj.t_detect + (s_hi - obj.s_detect) / conv.speed
    q_lo, q_hi = np.array(robot.q_lower, dtype=float), np.array(robot.q_upper, dtype=float)
    sign = {"ccw": robot.base_axis_sign, "cw": -robot.base_axis_sign}.get(direction or "", 0.0)
    if sign > 0:
        q_lo[0] = max(q_lo[0], place[0])
    elif sign < 0:
        q_hi[0] = min(q_hi[0], place[0])
    lbx = [[T_lo], q_lo, [0.0]]
    ubx = [[T_hi], q_hi, [60.0]]
    x0 = [[guess["T"]], np.asarray(guess["q_c"], dtype=float), [guess["T_c"]]]
    if kind == "trajectory":
        lo_b, hi_b = np.array(robot.q_lower, dtype=float), np.array(robot.q_upper, dtype=float)
        vm, am = robot.v_max, robot.a_max
        for name, lo, hi, cols in (("Qa", lo_b, hi_b, N + 1), ("Va", -vm, vm, N + 1), ("Ua", -am, am, N),
                                   ("Qb", lo_b, hi_b, N + 1), ("Vb", -vm, vm, N + 1), ("Ub", -am, am, N)):
            lbx.append(np.tile(lo, cols))
            ubx.append(np.tile(hi, cols))
            x0.append(np.asarray(guess[name], dtype=float).reshape(-1) if name in guess else np.zeros(n * cols))  # node-major, as ca.vec
    lbx, ubx = np.concatenate(lbx), np.concatenate(ubx)
    x0 = np.clip(np.concatenate(x0), lbx, ubx)
    lbg, ubg = _g_bounds(built, label)
    t0 = time.perf_counter()
    out = built["solver"](x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    wall = time.perf_counter() - t0
    stats = built["solver"].stats()
    status = str(stats.get("return_status", ""))
    xv = np.array(out["x"], dtype=float).ravel()
    g = np.array(built["g"](xv, p), dtype=float).ravel()
    viol = float(max(np.max(np.maximum(lbg - g, 0.0), initial=0.0), np.max(np.maximum(g - ubg, 0.0), initial=0.0),
                     np.max(np.maximum(lbx - xv, 0.0), initial=0.0), np.max(np.maximum(xv - ubx, 0.0), initial=0.0)))
    ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and viol < 1e-6
    T, qc, Tc = float(xv[0]), xv[1:1 + n].copy(), float(xv[1 + n])
    details = {}
    if kind == "trajectory":
        rest = xv[2 + n:]
        shapes = (("Qa", N + 1), ("Va", N + 1), ("Ua", N), ("Qb", N + 1), ("Vb", N + 1), ("Ub", N))
        at = 0
        for name, cols in shapes:
            details[name] = rest[at:at + n * cols].reshape(cols, n)
            at += n * cols
    s = obj.s_detect + conv.speed * (T - obj.t_detect)
    return CycleNLPResult(ok, status, s if ok else None, T if ok else None, qc if ok else None, Tc if ok else None,
                          T + hold + Tc if ok else None, int(stats.get("iter_count", 0)), wall, viol, details)
