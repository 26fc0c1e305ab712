"""The ``endpoint`` transcription: catch time and joint target only, the trapezoid law as a bound.

Variables ``x = [T, q_f]``: the catch time ``T`` [s] and the joint target ``q_f`` [rad].

    minimise    T
    subject to  p(q_f) = grasp position at s(T) = s_detect + speed (T - t_detect)   (3 equalities)
                rotation error of R(q_f) against the grasp rotation = 0               (3 equalities)
                trace(R_grasp^T R(q_f)) >= 1     (excludes the half-turn zeros of the error)
                -D_j(T - t_now) <= q_f,j - q0_j <= D_j(T - t_now)                   (per joint)
                s_lo <= s(T) <= s_hi,  T >= t_now         (as bounds on T)
                q_lower <= q_f <= q_upper, sign * (q_f,0 - q0_0) >= 0   (as bounds on q_f)
                the search's target rule (RendezvousProblem.target_bounds)  (as bounds on q_f)

``D_j`` is :func:`~intercept.models.timing.trapezoid_reach`: the largest distance joint ``j`` can
travel rest to rest in the available time. A joint that can reach ``q_f,j`` in time can also be
slowed down to arrive exactly at ``T`` (synchronisation), so the feasible ``T`` are exactly those
with ``t_r(s(T)) <= T``: the search's admissible region, and the optimum is its earliest point.
"""

from __future__ import annotations

import numpy as np

from intercept.exceptions import InvalidInput
from intercept.models.timing import trapezoid_reach_casadi

from .kinematics import rotation_error, tool_fk
from .problem import RendezvousProblem, TranscribedNLP

__all__ = ["build_endpoint"]


def build_endpoint(problem: RendezvousProblem, T_guess: float, q_guess: np.ndarray) -> TranscribedNLP:
    """Transcribe ``problem`` into the endpoint NLP.

    Args:
        problem: the rendezvous problem (one swivel direction).
        T_guess: initial guess of the catch time [s].
        q_guess: initial guess of the joint target [rad].

    Raises:
        InvalidInput: the scenario starts moving (the trapezoid law starts at rest; use the
            trajectory formulation).
    """
    import casadi as ca

    if np.any(problem.v0 != 0.0):
        raise InvalidInput(
            "the endpoint formulation models rest-to-rest trapezoids; the scenario has a non-zero "
            "start_velocity: use formulation='trajectory'"
        )
    n = problem.nq
    fk = tool_fk(problem.scenario.robot)
    T = ca.SX.sym("T")
    qf = ca.SX.sym("q_f", n)
    x = ca.vertcat(T, qf)
    p, R = fk(qf)
    s = problem.s_of_time(T)
    e_pos = p - problem.grasp_position_expr(s)
    e_rot, trace = rotation_error(R, ca.DM(problem.R_grasp))
    reach = trapezoid_reach_casadi(T - problem.t_now, problem.v_max, problem.a_max)
    dq = qf - ca.DM(problem.q0)
    g = ca.vertcat(e_pos, e_rot, trace, reach - dq, reach + dq)
    zeros6, inf_n = np.zeros(6), np.full(n, np.inf)
    lbg = np.concatenate([zeros6, [1.0], np.zeros(2 * n)])
    ubg = np.concatenate([zeros6, [np.inf], inf_n, inf_n])
    equality = np.concatenate([np.ones(6, bool), np.zeros(1 + 2 * n, bool)])

    T_lo, T_hi = problem.T_bounds
    q_lo, q_hi = problem.target_bounds()
    lbx = np.concatenate([[T_lo], q_lo])
    ubx = np.concatenate([[T_hi], q_hi])
    x0 = np.concatenate([[float(T_guess)], np.asarray(q_guess, dtype=float)])
    x0 = np.clip(x0, lbx, ubx)

    def decode(xv: np.ndarray) -> dict:
        xv = np.asarray(xv, dtype=float).ravel()
        return {"T": float(xv[0]), "q_f": xv[1:].copy(), "trajectory": None}

    return TranscribedNLP(
        formulation="endpoint", x=x, f=T, g=g, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, x0=x0,
        decode=decode, equality=equality,
    )
