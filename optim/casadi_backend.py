"""Common base of the back ends that wrap a CasADi ``nlpsol`` plugin."""

from __future__ import annotations

import time

import numpy as np

from .problem import TranscribedNLP
from .result import BackendOutput, NLPStatus

__all__ = ["CasadiNlpsolBackend"]


class CasadiNlpsolBackend:
    """A back end = a CasADi ``nlpsol`` plugin with options and a status classification.

    Subclasses set ``name`` and ``plugin`` and implement :meth:`options` and :meth:`classify`.

    Lifecycle: :meth:`solve` builds a fresh ``nlpsol`` for the transcription, runs it once from
    ``nlp.x0`` and returns a :class:`BackendOutput`; the back end object itself keeps no state.
    """

    name = ""
    plugin = ""

    def unavailable_reason(self) -> str:
        """Empty if usable here, else why not."""
        import casadi as ca

        return "" if ca.has_nlpsol(self.plugin) else f"CasADi {ca.__version__} has no nlpsol plugin {self.plugin!r}"

    def options(self, nlp: TranscribedNLP) -> dict:
        """``nlpsol`` options for this transcription."""
        raise NotImplementedError

    def classify(self, stats: dict) -> NLPStatus:
        """Map the solver's stats to an :class:`NLPStatus` (before the constraint check)."""
        raise NotImplementedError

    def return_status(self, stats: dict) -> str:
        """The solver's own status as a readable string (default: ``stats["return_status"]``)."""
        return str(stats.get("return_status", "unknown"))

    def solve(self, nlp: TranscribedNLP) -> BackendOutput:
        """Solve ``nlp`` from ``nlp.x0``; never raises on a solver failure (it is classified)."""
        import casadi as ca

        t0 = time.perf_counter()
        solver = ca.nlpsol(f"{nlp.formulation}_" + self.name.replace("-", "_"), self.plugin, {"x": nlp.x, "f": nlp.f, "g": nlp.g}, self.options(nlp))
        try:
            res = solver(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        except RuntimeError as exc:  # a plugin raising on e.g. a NaN evaluation
            return BackendOutput(np.array(nlp.x0, dtype=float), float("nan"), NLPStatus.FAILED, f"error: {exc}", 0, time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        try:
            stats = solver.stats()
        except RuntimeError as exc:  # seen with sqpmethod + eigen-clip
            stats = {"return_status": f"no stats: {exc}"}
        x = np.array(res["x"], dtype=float).ravel()
        return BackendOutput(
            x=x,
            objective=float(res["f"]),
            status=self.classify(stats),
            return_status=self.return_status(stats),
            iterations=int(stats.get("iter_count", 0)),
            solve_time_s=elapsed,
        )
