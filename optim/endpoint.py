"""The ``endpoint`` transcription: catch time and joint target only, the trapezoid law as a bound.

Variables ``x = [T, q_f]``: the catch time ``T`` [s] and the joint target ``q_f`` [rad].

    minimise    T
    subject to  p(q_f) = grasp position at s(T) = s_detect + speed (T - t_detect)   (3 equalities)
                rotation error of R(q_f) against the grasp rotation = 0               (3 equalities)
                trace(R_grasp^T R(q_f)) >= 1     (excludes the half-turn zeros of the error)
                -D_j(T - t_now) <= q_f,j - q0_j <= D_j(T - t_now)                   (per joint)
                sign_k flag_k(q_f) >= 0 for the branch's shoulder/elbow/wrist flags  (analytic IK arms)
                s_lo <= s(T) <= s_hi,  T >= t_now         (as bounds on T)
                q_lower <= q_f <= q_upper, base on the allowed side of q0_0 (as bounds on q_f)

``D_j`` is :func:`~intercept.models.timing.trapezoid_reach`: the largest distance joint ``j`` can
travel rest to rest in the available time. A joint that can reach ``q_f,j`` in time can also be
slowed down to arrive exactly at ``T`` (synchronisation), so the feasible ``T`` are exactly those
with ``t_r(s(T)) <= T`` on the branch and base direction of the solve: the search's admissible
region on that curve, and the optimum is its earliest point.

Built once per robot (:func:`build_endpoint`): the start state, belt, object and limits are CasADi
parameters or bounds, set per solve by the returned transcription's ``instance``.
"""

from __future__ import annotations

import numpy as np

from intercept.models.timing import trapezoid_reach_casadi

from .kinematics import branch_flags, rotation_error, tool_fk
from .problem import NLPInstance, RendezvousProblem, TranscribedNLP, parameter_symbols

__all__ = ["build_endpoint"]


def build_endpoint(robot) -> TranscribedNLP:
    """The endpoint NLP of ``robot`` (a :class:`~intercept.models.robot.Robot`), symbolic in
    the problem's numbers. Rest-to-rest only: the caller refuses a moving start."""
    import casadi as ca

    n = robot.nq
    fk = tool_fk(robot)
    par = parameter_symbols(ca, n)
    T = ca.SX.sym("T")
    qf = ca.SX.sym("q_f", n)
    x = ca.vertcat(T, qf)
    p, R = fk(qf)
    s = par.s_of_time(T)
    e_pos = p - par.grasp_position(s)
    e_rot, trace = rotation_error(R, par.R_grasp)
    reach = trapezoid_reach_casadi(T - par.t_now, par.v_max, par.a_max)
    dq = qf - par.q0
    rows = [e_pos, e_rot, trace, reach - dq, reach + dq]
    flag_rows = None
    if robot.analytic_ik is not None:
        flag_rows = 7 + 2 * n
        rows.append(branch_flags(ca, robot.analytic_ik.flag_terms(), qf, par.R_grasp, par.grasp_position(s)))
    g = ca.vertcat(*rows)
    n_flags = 0 if flag_rows is None else 3
    equality = np.concatenate([np.ones(6, bool), np.zeros(1 + 2 * n + n_flags, bool)])

    # the constraint bounds of every instance, but for the branch flags' (set per solve)
    inf_n = np.full(n, np.inf)
    lbg_all = np.concatenate([np.zeros(6), [1.0], np.zeros(2 * n), np.zeros(n_flags)])
    ubg_all = np.concatenate([np.zeros(6), [np.inf], inf_n, inf_n, np.zeros(n_flags)])

    def instance(problem: RendezvousProblem, direction: str, label: int | None, guess) -> NLPInstance:
        lbg, ubg = lbg_all.copy(), ubg_all.copy()
        nlp.flag_bounds(lbg, ubg, label)
        T_lo, T_hi = problem.T_bounds
        q_lo, q_hi = problem.target_bounds(direction)
        lbx = np.concatenate([[T_lo], q_lo])
        ubx = np.concatenate([[T_hi], q_hi])
        x0 = np.clip(np.concatenate([[float(guess[0])], np.asarray(guess[1], dtype=float)]), lbx, ubx)
        return NLPInstance(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=problem.parameters())

    def decode(xv: np.ndarray, t_now: float) -> dict:
        xv = np.asarray(xv, dtype=float).ravel()
        return {"T": float(xv[0]), "q_f": xv[1:].copy(), "trajectory": None}

    nlp = TranscribedNLP(
        formulation="endpoint", x=x, p=par.p, f=T, g=g, equality=equality, flag_rows=flag_rows,
        instance=instance, decode=decode,
    )
    return nlp
