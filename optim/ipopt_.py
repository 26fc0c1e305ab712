"""The ``ipopt`` back end: CasADi's bundled Ipopt (interior point, exact Hessian, MUMPS)."""

from __future__ import annotations

from .casadi_backend import CasadiNlpsolBackend
from .problem import TranscribedNLP
from .result import NLPStatus

__all__ = ["IpoptBackend", "BACKEND"]

_SOLVED = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
_INFEASIBLE = {"Infeasible_Problem_Detected", "Local_Infeasibility"}


class IpoptBackend(CasadiNlpsolBackend):
    """Ipopt with tight tolerances (1e-10) and no printing."""

    name = "ipopt"
    plugin = "ipopt"

    def options(self, nlp: TranscribedNLP) -> dict:
        return {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-10,
            "ipopt.constr_viol_tol": 1e-10,
            "ipopt.max_iter": 500,
            "ipopt.mu_strategy": "adaptive",
        }

    def classify(self, stats: dict) -> NLPStatus:
        status = str(stats.get("return_status", ""))
        if status in _SOLVED:
            return NLPStatus.SOLVED
        if status in _INFEASIBLE:
            return NLPStatus.INFEASIBLE
        if status == "Maximum_Iterations_Exceeded":
            return NLPStatus.MAX_ITERATIONS
        return NLPStatus.FAILED


BACKEND = IpoptBackend()
