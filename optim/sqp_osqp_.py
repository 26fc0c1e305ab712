"""The ``sqp-osqp`` back end: CasADi's ``sqpmethod`` with OSQP solving the QP subproblems.

Plainly configured, sqpmethod + OSQP is fragile here: the exact Lagrangian Hessian is indefinite
(OSQP needs a convex QP) and, from a point where the linearised constraints are inconsistent
(e.g. a swivel direction that cannot catch), OSQP's failed QP step throws the iterate far away.
This back end therefore

1. convexifies the exact Hessian (``convexify_strategy="regularize"``), with solution polishing
   on and OSQP tolerances of 1e-9 (endpoint) or 1e-6 (trajectory, whose SQP dual tolerance is
   also loosened to 1e-4: OSQP's multipliers cannot meet a tight one in reasonable time);
2. if that SQP run fails, solves a feasibility problem (phase 1: minimise the squared norm of
   residual variables added to every constraint, whose QPs are always feasible) with the same SQP;
   if its minimum violation exceeds :data:`PHASE1_TOL`, the problem is reported INFEASIBLE
   (locally, as Ipopt's own infeasibility verdict), else the main SQP is restarted from the
   feasible point found, once.

A run that still does not converge is reported FAILED / MAX_ITERATIONS, never as a solution.
"""

from __future__ import annotations

import time

import numpy as np

from .casadi_backend import Built, CasadiNlpsolBackend, guarded
from .problem import NLPInstance, TranscribedNLP
from .result import BackendOutput, NLPStatus

__all__ = ["SqpOsqpBackend", "BACKEND", "PHASE1_TOL"]

PHASE1_TOL = 1e-6  # minimum constraint violation (max norm) above which the NLP is declared infeasible
PHASE1_MAX_ITER = 500  # phase-1 SQP iterations (its regularised steps are short)


class SqpOsqpBackend(CasadiNlpsolBackend):
    """sqpmethod + OSQP, exact Hessian convexified, with an elastic phase 1 on failure."""

    name = "sqp-osqp"
    plugin = "sqpmethod"

    def unavailable_reason(self) -> str:
        import casadi as ca

        why = super().unavailable_reason()
        if not why and not ca.has_conic("osqp"):
            why = f"CasADi {ca.__version__} has no conic plugin 'osqp'"
        return why

    def options(self, nlp: TranscribedNLP) -> dict:
        # The small endpoint NLP affords tight QP and dual tolerances. On the trajectory NLP
        # (hundreds of variables) OSQP's first-order multipliers cannot meet a tight dual test
        # in reasonable time: primal feasibility stays at 1e-8 and the dual test is loosened to
        # 1e-4 (the catch time then agrees with Ipopt's to ~1e-9 s on the presets).
        staged = nlp.formulation == "trajectory"
        eps = 1e-6 if staged else 1e-9
        return {
            "print_time": False,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "qpsol": "osqp",
            "qpsol_options": {
                "error_on_fail": False,
                "osqp": {
                    "verbose": False, "eps_abs": eps, "eps_rel": eps, "polish": True,
                    "max_iter": 4000 if staged else 20000,
                },
            },
            "hessian_approximation": "exact",
            "convexify_strategy": "regularize",
            "convexify_margin": 1e-6,
            "max_iter": 100,
            "tol_pr": 1e-8 if staged else 1e-9,
            "tol_du": 1e-4 if staged else 1e-7,
            "error_on_fail": False,
        }

    def classify(self, stats: dict) -> NLPStatus:
        status = str(stats.get("return_status", ""))
        if stats.get("success", False):
            return NLPStatus.SOLVED
        if "infeasib" in status.lower():
            return NLPStatus.INFEASIBLE
        if "max_iter" in status.lower() or "maximum" in status.lower():
            return NLPStatus.MAX_ITERATIONS
        return NLPStatus.FAILED

    def _phase1_solver(self, built: Built):
        """The phase-1 problem of ``built.nlp``, built once with it: ``min 0.5 |r|^2`` s.t.
        ``lbg <= g(x, p) + r <= ubg`` and the (always satisfiable) bounds on ``x``: a smooth
        problem with consistent linearisations, strongly convex in ``r``."""
        solver = built.extra.get("phase1")
        if solver is None:
            import casadi as ca

            nlp = built.nlp
            r = ca.SX.sym("r", int(nlp.g.shape[0]))
            opts = {**self.options(nlp), "max_iter": PHASE1_MAX_ITER}
            with guarded() as guard:
                with guard.solving():
                    solver = ca.nlpsol("phase1", self.plugin, {"x": ca.vertcat(nlp.x, r), "p": nlp.p, "f": 0.5 * ca.sumsqr(r), "g": nlp.g + r}, opts)
            built.extra["phase1"] = solver
        return solver

    def _phase1(self, built: Built, inst: NLPInstance):
        """Minimise the constraint violation of ``inst`` from its ``x0``.

        Returns:
            ``(x, violation, iterations, ok)``, with ``violation = |r|_inf`` at the answer.
        """
        nlp = built.nlp
        ng = int(nlp.g.shape[0])
        xc = np.clip(inst.x0, inst.lbx, inst.ubx)
        g0 = nlp.g_value(xc, inst.p)
        r0 = np.clip(g0, inst.lbg, inst.ubg) - g0
        big = NLPInstance(
            x0=np.concatenate([xc, r0]), lbx=np.concatenate([inst.lbx, np.full(ng, -np.inf)]),
            ubx=np.concatenate([inst.ubx, np.full(ng, np.inf)]), lbg=inst.lbg, ubg=inst.ubg, p=inst.p,
        )
        res, stats, err = self.run(self._phase1_solver(built), big)
        if res is None:
            raise RuntimeError(err)
        zv = res["x"]
        nx = nlp.x.shape[0]
        # A convex QP model that offers no descent direction is first-order stationarity of the
        # phase-1 problem, even when OSQP's multipliers are too loose for the dual test.
        status = str(stats.get("return_status", "")).lower()
        ok = bool(stats.get("success", False)) or "too_small" in status or "too small" in status
        return zv[:nx], float(np.max(np.abs(zv[nx:]), initial=0.0)), int(stats.get("iter_count", 0)), ok

    def solve(self, built: Built, inst: NLPInstance) -> BackendOutput:
        t0 = time.perf_counter()
        first = super().solve(built, inst)
        if first.status is NLPStatus.SOLVED:
            return first
        iterations = first.iterations
        try:
            with built.lock:
                x1, viol, it1, ok1 = self._phase1(built, inst)
        except RuntimeError as exc:
            return BackendOutput(first.x, first.objective, first.status, f"{first.return_status}; phase 1 error: {exc}", iterations, time.perf_counter() - t0, first.g)
        iterations += it1
        if ok1 and viol > PHASE1_TOL:
            return BackendOutput(
                x1, float("nan"), NLPStatus.INFEASIBLE,
                f"{first.return_status}; phase 1: locally infeasible (minimum violation {viol:.3g})",
                iterations, time.perf_counter() - t0,
            )
        if not ok1:
            return BackendOutput(first.x, first.objective, first.status, f"{first.return_status}; phase 1 did not converge", iterations, time.perf_counter() - t0, first.g)
        restart = NLPInstance(**{**inst.__dict__, "x0": np.clip(x1, inst.lbx, inst.ubx)})
        second = super().solve(built, restart)
        return BackendOutput(
            second.x, second.objective, second.status,
            f"{second.return_status} (restarted from phase 1 after {first.return_status})",
            iterations + second.iterations, time.perf_counter() - t0, second.g,
        )


BACKEND = SqpOsqpBackend()
