"""Input checks shared by the models: readable values in messages, float vectors, file paths."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from intercept.exceptions import InvalidInput

__all__ = ["show_value", "float_vector", "path_arg", "regular_file"]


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
    if "\0" in text:
        raise InvalidInput(f"{what} path {show_value(text)} contains a NUL character")
    return Path(text)


def regular_file(path: Path, what: str, max_bytes: int, error=InvalidInput) -> None:
    """Refuse anything but an existing regular file of at most ``max_bytes`` (a directory, a
    FIFO or device that would block or never end, a file too large to be a ``what``)."""
    import stat

    where = str(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise error(f"cannot read {what} file {where!r}: it does not exist") from None
    except OSError as exc:
        raise error(f"cannot read {what} file {where!r}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} path {where!r} is a directory, not a {what} file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} path {where!r} is not a regular file (a pipe or device is not read)")
    if st.st_size > max_bytes:
        raise error(f"{what} file {where!r} has {st.st_size} bytes, more than the {max_bytes} a {what} file may have")
