"""CasADi formulations of the minimum-time rendezvous (installed as ``intercept.optim``).

Problem, transcription and solver are chosen separately::

    from intercept import Scenario
    from intercept.optim import solve_rendezvous
    res = solve_rendezvous(Scenario.preset("front-center"), formulation="endpoint", solver="ipopt")
    res.success, res.catch_time, res.s, res.q_f

* problem: :class:`~intercept.optim.problem.RendezvousProblem` (earliest admissible catch);
* transcriptions: :mod:`.endpoint` (catch time + joint target), :mod:`.trajectory` (multiple
  shooting with free final time);
* back ends: ``ipopt``, ``sqp-osqp``, ``fatrop`` (registered if the CasADi plugin exists).

casadi is imported only inside the functions that build or solve an NLP, never at package
import time.
"""

from .backends import KNOWN_SOLVERS, available_solvers
from .result import NLPResult, NLPStatus
from .solve import FORMULATIONS, WARM_STARTS, solve_rendezvous

__all__ = [
    "FORMULATIONS",
    "KNOWN_SOLVERS",
    "NLPResult",
    "NLPStatus",
    "WARM_STARTS",
    "available_solvers",
    "solve_rendezvous",
]
