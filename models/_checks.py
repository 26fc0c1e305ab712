"""Input checks shared by the models: readable values in messages, float vectors, file paths."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from intercept.exceptions import InvalidInput

__all__ = ["show_value", "float_vector", "path_arg"]


def show_value(v) -> str:
    """``repr(v)`` for a message, shortened for integers too long to read and for long reprs."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**20:
        try:
            digits = str(abs(v))
        except ValueError:  # beyond sys.get_int_max_str_digits()
            return "an integer too long to print"
        return f"{'-' if v < 0 else ''}{digits[:3]}... ({len(digits)}-digit integer)"
    try:
        text = repr(v)
    except ValueError:
        return f"<{type(v).__name__} too large to print>"
    return text if len(text) <= 80 else text[:77] + "..."


def float_vector(values, what: str, expected: str, *, error=InvalidInput) -> np.ndarray:
    """``values`` as a flat float array, else ``error`` saying ``what`` must be ``expected``."""
    if isinstance(values, (str, bytes, dict)):
        raise error(f"{what} must be {expected}, got {type(values).__name__}: {show_value(values)}")
    try:
        return np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{what} must be {expected}, got {show_value(values)}") from None


def path_arg(path, what: str) -> Path:
    """``path`` (a str or os.PathLike, not empty) as a Path, else InvalidInput naming ``what``."""
    text = os.fspath(path) if isinstance(path, os.PathLike) else path
    if not isinstance(text, str):
        raise InvalidInput(f"{what} path must be a str or os.PathLike, got {type(path).__name__}: {show_value(path)}")
    if text == "":
        raise InvalidInput(f"empty {what} path")
    return Path(text)
