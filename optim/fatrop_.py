"""The ``fatrop`` back end: CasADi's bundled Fatrop (interior point, Riccati-based, for staged OCPs).

Fatrop factorises the KKT system stage by stage, so it needs the NLP in optimal-control form:
variables ordered ``[x_0, u_0, x_1, u_1, ..., x_N]`` and, for each interval ``k``, first the
``nx[k+1]`` gap-closing equalities written exactly as ``x_{k+1} - F(x_k, u_k)`` (identity in
``x_{k+1}``, nothing else of later stages), then the ``ng[k]`` other constraints of stage ``k``;
the ``ng[N]`` terminal constraints come last. The trajectory transcription is built that way and
hands the stage sizes over in ``TranscribedNLP.stage_structure`` (``N`` and ``nx``, ``nu``, ``ng``
lists of length ``N + 1``); this back end passes them with ``structure_detection="manual"``
(deterministic, unlike ``"auto"``, which infers them from the Jacobian sparsity).

A transcription without stages (the endpoint NLP: a handful of variables, no dynamics) is solved
as a single stage (``N = 0``: no states, every variable a control of stage 0).

Fatrop's return flag is classified by :meth:`FatropBackend.classify`; only "Success" (0) and
"StopAtAcceptablePoint" (3) are SOLVED, and the constraint check of
:func:`~intercept.optim.solve_rendezvous` still applies to them.
"""

from __future__ import annotations

from intercept.exceptions import InvalidInput

from .casadi_backend import CasadiNlpsolBackend
from .problem import TranscribedNLP
from .result import NLPStatus

__all__ = ["FatropBackend", "BACKEND", "RETURN_FLAGS"]

# fatrop::IpSolverReturnFlag, in order (stats["fatrop"]["return_flag"])
RETURN_FLAGS = (
    "Success", "MaxIterExceeded", "StopAtTinyStep", "StopAtAcceptablePoint", "LocalInfeasibility",
    "FeasiblePointFound", "DivergingIterates", "ErrorInStepComputation", "InvalidOption",
    "InternalError", "Unknown",
)
_SOLVED = {"Success", "StopAtAcceptablePoint"}
_INFEASIBLE = {"LocalInfeasibility"}


def _structure(nlp: TranscribedNLP) -> dict:
    """``N``, ``nx``, ``nu``, ``ng`` for fatrop's manual structure, checked against ``nlp``'s sizes.

    Raises:
        InvalidInput: the stage sizes do not add up to the NLP's variables and constraints.
    """
    n_var, n_con = int(nlp.x.shape[0]), int(nlp.g.shape[0])
    st = nlp.stage_structure
    if st is None:  # one stage, no states: all variables are controls of stage 0
        return {"N": 0, "nx": [0], "nu": [n_var], "ng": [n_con]}
    N = int(st["N"])
    nx, nu, ng = (list(map(int, st[k])) for k in ("nx", "nu", "ng"))
    if not (len(nx) == len(nu) == len(ng) == N + 1) or sum(nx) + sum(nu) != n_var or sum(nx[1:]) + sum(ng) != n_con:
        raise InvalidInput(
            f"the {nlp.formulation} NLP's stage structure (N = {N}, nx = {nx}, nu = {nu}, ng = {ng}) does not "
            f"match its {n_var} variables and {n_con} constraints"
        )
    return {"N": N, "nx": nx, "nu": nu, "ng": ng}


class FatropBackend(CasadiNlpsolBackend):
    """Fatrop with the stage structure given explicitly, tight tolerances, a small initial barrier
    parameter and no printing."""

    name = "fatrop"
    plugin = "fatrop"

    def options(self, nlp: TranscribedNLP) -> dict:
        return {
            "print_time": False,
            "structure_detection": "manual",
            **_structure(nlp),
            "fatrop": {
                "print_level": 0,
                "tol": 1e-10,
                "constr_viol_tol": 1e-10,
                "max_iter": 500,
                # The barrier starts small: the starts are close to the answer (the search's
                # catch or a tabulated point), so a large initial mu only pulls the iterate away.
                # Measured on the presets: 7 iterations instead of 14-17 (trajectory, N = 40),
                # 5 instead of 7-9 (endpoint), the same answers, cold starts too.
                "mu_init": 1e-6,
            },
        }

    def classify(self, stats: dict) -> NLPStatus:
        flag = self._flag(stats)
        if flag in _SOLVED:
            return NLPStatus.SOLVED
        if flag in _INFEASIBLE:
            return NLPStatus.INFEASIBLE
        if flag == "MaxIterExceeded":
            return NLPStatus.MAX_ITERATIONS
        return NLPStatus.FAILED

    @staticmethod
    def _flag(stats: dict) -> str:
        flag = (stats.get("fatrop") or {}).get("return_flag")
        if isinstance(flag, (int, float)) and 0 <= int(flag) < len(RETURN_FLAGS):
            return RETURN_FLAGS[int(flag)]
        return f"unknown fatrop return flag {flag!r} (return_status {stats.get('return_status')!r})"

    def return_status(self, stats: dict) -> str:
        return self._flag(stats)


BACKEND = FatropBackend()
