"""The ``trajectory`` transcription: direct multiple shooting with a free final time.

``N`` intervals of equal length ``h = (T - t_now) / N`` with piecewise-constant joint
accelerations, integrated exactly (``q+ = q + h qd + h^2 a / 2``, ``qd+ = qd + h a``).
Variables are ordered stage by stage, ``[X_0, U_0, X_1, U_1, ..., X_N]`` with the state
``X_k = (q_k [rad], qd_k [rad/s], T_k [s])`` (the catch time carried as a constant state, so the
problem keeps the optimal-control structure that fatrop exploits) and the control
``U_k = a_k [rad/s^2]``. The constraints follow the same order: the ``N`` gap-closing blocks
``X_{k+1} - F(X_k, U_k)``, then the terminal constraints; ``TranscribedNLP.stage_structure``
gives the stage sizes (``N`` and per-stage ``nx``, ``nu``, ``ng`` lists of length ``N + 1``).

    minimise    T
    subject to  X_0 = (q0, v0, T),  gap-closing dynamics on every interval
                |a_k| <= a_max, |qd_k| <= v_max, q_lower <= q_k <= q_upper   (bounds, every node)
                sign * qd_k,0 >= 0 on every node for swivel "cw"/"ccw" (at rest only)
                q_N within the limits, base on the allowed side (RendezvousProblem.target_bounds)
                sign_k flag_k(q_N) >= 0: the branch's shoulder/elbow/wrist flags (analytic IK arms)
                tool pose at q_N = grasp pose at s(T), trace(R_grasp^T R(q_N)) >= 1
                qd_N = 0, or (match_belt_velocity) tool velocity = belt velocity, no rotation
                s_lo <= s(T) <= s_hi

Velocities are linear within an interval, so the node bounds on ``qd`` (and the swivel sign) hold
everywhere; positions are quadratic, so the joint limits are imposed at the nodes (the samples).
The bang-coast-bang trapezoid is representable only when its switching times fall on the grid,
so the optimum ``T`` is slightly above the endpoint formulation's and approaches it as ``N`` grows.
"""

from __future__ import annotations

import numpy as np

from intercept.models.timing import synchronised_trapezoid

from .kinematics import branch_flags, rotation_error, tool_fk
from .problem import NLPInstance, RendezvousProblem, TranscribedNLP, parameter_symbols, swivel_sign

__all__ = ["build_trajectory", "trapezoid_guess"]


def trapezoid_guess(q0: np.ndarray, q_f: np.ndarray, duration: float, v_max: np.ndarray, a_max: np.ndarray, N: int):
    """Synchronised trapezoid samples from ``q0`` to ``q_f`` [rad] in ``duration`` [s] at the
    N + 1 nodes (:func:`~intercept.models.timing.synchronised_trapezoid`).

    Returns:
        ``(q, qd, a)``: node positions ``(N+1, n)``, node velocities ``(N+1, n)`` and interval
        accelerations ``(N, n)`` consistent with the velocities.
    """
    duration = max(float(duration), 1e-3)
    t = np.linspace(0.0, duration, N + 1)
    q, qd, _ = synchronised_trapezoid(q0, q_f, duration, v_max, a_max, t)
    acc = np.diff(qd, axis=0) / (duration / N)
    return q, qd, acc


def build_trajectory(robot, N: int = 40, match_belt_velocity: bool = False) -> TranscribedNLP:
    """The multiple-shooting NLP of ``robot`` with ``N`` intervals, symbolic in the problem's numbers.

    Args:
        robot: a :class:`~intercept.models.robot.Robot`.
        N: number of intervals (>= 2; checked by the caller).
        match_belt_velocity: end with the tool moving with the belt (linear velocity = belt
            velocity, no angular velocity) instead of at rest.

    The returned transcription's ``instance(problem, direction, label, (T_guess, q_guess))``
    starts from a synchronised trapezoid-like profile from ``q0`` to ``q_guess``.
    """
    import casadi as ca

    n = robot.nq
    fk = tool_fk(robot)
    par = parameter_symbols(ca, n)
    nx, nu = 2 * n + 1, n
    X = [ca.SX.sym(f"X{k}", nx) for k in range(N + 1)]
    U = [ca.SX.sym(f"U{k}", nu) for k in range(N)]
    parts = []
    for k in range(N):
        parts += [X[k], U[k]]
    parts.append(X[N])
    x = ca.vertcat(*parts)

    g, lbg, ubg, eq = [], [], [], []
    for k in range(N):
        q, qd, T = X[k][:n], X[k][n : 2 * n], X[k][2 * n]
        a = U[k]
        h = (T - par.t_now) / N
        f_next = ca.vertcat(q + h * qd + 0.5 * h**2 * a, qd + h * a, T)
        g.append(X[k + 1] - f_next)
        lbg.append(np.zeros(nx))
        ubg.append(np.zeros(nx))
        eq.append(np.ones(nx, bool))

    qN, qdN, TN = X[N][:n], X[N][n : 2 * n], X[N][2 * n]
    p, R = fk(qN)
    p_grasp = par.grasp_position(par.s_of_time(TN))
    e_pos = p - p_grasp
    e_rot, trace = rotation_error(R, par.R_grasp)
    g += [e_pos, e_rot, trace]
    lbg += [np.zeros(6), [1.0]]
    ubg += [np.zeros(6), [np.inf]]
    eq += [np.ones(6, bool), [False]]
    if match_belt_velocity:
        v_tool = ca.jtimes(p, qN, qdN)
        w_err = ca.jtimes(e_rot, qN, qdN)
        g += [v_tool - par.speed * par.d, w_err]
        lbg.append(np.zeros(6))
        ubg.append(np.zeros(6))
        eq.append(np.ones(6, bool))
    flag_rows = None
    if robot.analytic_ik is not None:
        flag_rows = N * nx + sum(int(np.size(b)) for b in lbg[N:])
        g.append(branch_flags(ca, robot.analytic_ik.flag_terms(), qN, par.R_grasp, p_grasp))
        lbg.append(np.zeros(3))
        ubg.append(np.zeros(3))
        eq.append(np.zeros(3, bool))
    lbg_c, ubg_c = np.concatenate(lbg), np.concatenate(ubg)
    n_terminal = sum(int(np.size(b)) for b in lbg[N:])  # rows after the N * nx gap-closing ones
    stride = nx + nu

    def instance(problem: RendezvousProblem, direction: str, label: int | None, guess) -> NLPInstance:
        lbg_i, ubg_i = lbg_c.copy(), ubg_c.copy()
        nlp.flag_bounds(lbg_i, ubg_i, label)
        T_lo, T_hi = problem.T_bounds
        T_lo = max(T_lo, problem.t_now + 1e-3)
        # at rest: the base turns one way all along (a time-optimal move to a target at rest is
        # monotone); arriving with the belt's velocity it may have to turn back at the end, so
        # the rule is the search's there: the target on the allowed side (target_bounds)
        sign = 0.0 if match_belt_velocity else swivel_sign(robot, direction)
        v_lo, v_hi = -problem.v_max.copy(), problem.v_max.copy()
        if sign > 0:
            v_lo[0] = 0.0
        elif sign < 0:
            v_hi[0] = 0.0
        x_lo = np.concatenate([problem.q_lower, v_lo, [T_lo]])
        x_hi = np.concatenate([problem.q_upper, v_hi, [T_hi]])
        lbx, ubx = [], []
        for k in range(N + 1):
            lo, hi = x_lo.copy(), x_hi.copy()
            if k == 0:
                lo[: 2 * n] = hi[: 2 * n] = np.concatenate([problem.q0, problem.v0])
            if k == N:
                lo[:n], hi[:n] = problem.target_bounds(direction)
                if not match_belt_velocity:
                    lo[n : 2 * n] = hi[n : 2 * n] = 0.0
            lbx.append(lo)
            ubx.append(hi)
            if k < N:
                lbx.append(-problem.a_max)
                ubx.append(problem.a_max.copy())
        lbx, ubx = np.concatenate(lbx), np.concatenate(ubx)
        T_guess = float(np.clip(guess[0], T_lo, T_hi))
        qg, qdg, ag = trapezoid_guess(problem.q0, guess[1], T_guess - problem.t_now, problem.v_max, problem.a_max, N)
        qdg[0] = problem.v0
        x0 = []
        for k in range(N + 1):
            x0.append(np.concatenate([qg[k], qdg[k], [T_guess]]))
            if k < N:
                x0.append(ag[k])
        x0 = np.clip(np.concatenate(x0), lbx, ubx)
        return NLPInstance(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg_i, ubg=ubg_i, p=problem.parameters())

    def decode(xv: np.ndarray, t_now: float) -> dict:
        xv = np.asarray(xv, dtype=float).ravel()
        states = np.array([xv[k * stride : k * stride + nx] for k in range(N + 1)])
        controls = np.array([xv[k * stride + nx : (k + 1) * stride] for k in range(N)])
        T = float(states[-1, 2 * n])
        traj = {
            "t": t_now + np.linspace(0.0, T - t_now, N + 1),
            "q": states[:, :n].copy(),
            "qdot": states[:, n : 2 * n].copy(),
            "qddot": controls,
        }
        return {"T": T, "q_f": states[-1, :n].copy(), "trajectory": traj}

    nlp = TranscribedNLP(
        formulation="trajectory", x=x, p=par.p, f=TN, g=ca.vertcat(*g), equality=np.concatenate(eq),
        flag_rows=flag_rows, instance=instance, decode=decode,
        stage_structure={"N": N, "nx": [nx] * (N + 1), "nu": [nu] * N + [0], "ng": [0] * N + [n_terminal]},
    )
    return nlp
