"""Registry of NLP back ends, each in its own module and registered behind a guarded import.

A back end is an object with ``name`` and ``build(nlp) -> Built`` and ``solve(built, instance) -> BackendOutput``. A back
end whose plugin is missing from the installed CasADi is simply not registered, so asking for it
raises :class:`~intercept.exceptions.SolverNotFound` listing the ones that were found.
"""

from __future__ import annotations

import importlib
from typing import Any

from intercept.exceptions import SolverNotFound

__all__ = ["KNOWN_SOLVERS", "available_solvers", "get_backend"]

# name -> module (relative to this package) defining BACKEND
KNOWN_SOLVERS: dict[str, str] = {"ipopt": "ipopt_", "sqp-osqp": "sqp_osqp_", "fatrop": "fatrop_"}

_registry: dict[str, Any] | None = None
_missing: dict[str, str] = {}


def _load() -> dict[str, Any]:
    global _registry
    if _registry is None:
        reg: dict[str, Any] = {}
        for name, module in KNOWN_SOLVERS.items():
            try:
                mod = importlib.import_module(f"{__package__}.{module}")
                backend = mod.BACKEND
                why = backend.unavailable_reason()
            except ImportError as exc:  # casadi itself, or a plugin module, missing
                why = str(exc)
            if why:
                _missing[name] = why
            else:
                reg[name] = backend
        _registry = reg
    return _registry


def available_solvers() -> tuple[str, ...]:
    """Names of the back ends usable here."""
    return tuple(_load())


def get_backend(name: str) -> Any:
    """The back end called ``name``.

    Raises:
        SolverNotFound: unknown name, or its CasADi plugin is not installed (the message says
            which, and lists the found solvers).
    """
    reg = _load()
    if name in reg:
        return reg[name]
    found = ", ".join(reg) or "(none)"
    if name in _missing:
        raise SolverNotFound(f"solver {name!r} is not available here ({_missing[name]}); found solvers: [{found}]")
    raise SolverNotFound(f"unknown solver {name!r}; found solvers: [{found}]")
