"""Shared bits of the plotting modules: the lazy matplotlib imports, the colours, output files."""

from __future__ import annotations

from pathlib import Path

from intercept.exceptions import InvalidInput, MissingDependency
from intercept.models._checks import path_arg

_NEEDS = "plotting needs matplotlib: pip install 'conveyor-intercept[plot]'"

# Colours (colour-blind safe "tableau" picks), one place.
_C_OBJECT = "black"
_C_USED = "tab:blue"
_C_SWIVEL = {"cw": "tab:orange", "ccw": "tab:purple"}
_C_ADMISSIBLE = "tab:green"
_C_PROBE = "0.35"
_C_SEARCH = "tab:red"
_C_CATCH = "gold"


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependency(_NEEDS) from exc
    return plt


def _agg_figure(**kwargs):
    """A stand-alone Figure on an Agg canvas: no pyplot, the user's backend is left alone."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependency(_NEEDS) from exc
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path, metadata: dict | None = None) -> None:
    """Write ``fig`` to ``path`` (checked by :func:`_output_path`), in the format of its extension
    (``metadata``: matplotlib's, text stored in the file)."""
    try:
        fig.savefig(path, bbox_inches="tight", format=path.suffix[1:].lower(), metadata=metadata)
    except OSError as exc:
        raise InvalidInput(f"cannot write the plot to {str(path)!r}: {exc.strerror or exc}") from None


def _output_path(path) -> Path:
    """The file :func:`save_scenario_plot` writes for ``path``: ``path`` itself, with ``.png``
    appended if it has no extension.

    Raises:
        InvalidInput: ``path`` is not a path, is empty or a directory, its folder does not exist,
            or its extension is not an image format matplotlib writes (the supported ones are
            listed).
        MissingDependency: matplotlib is not installed.
    """
    supported = sorted(_agg_figure().canvas.get_supported_filetypes())
    path = path_arg(path, "plot")
    text = str(path)
    if path.is_dir():
        raise InvalidInput(f"cannot write the plot to {text!r}: it is a directory")
    if not path.parent.is_dir():
        raise InvalidInput(f"cannot write the plot to {text!r}: folder {str(path.parent)!r} does not exist")
    if not path.suffix:
        path = path.with_name(path.name + ".png")
    ext = path.suffix[1:].lower()
    if ext not in supported:
        raise InvalidInput(
            f"cannot write the plot to {text!r}: unsupported format {path.suffix!r}; "
            f"supported: {', '.join('.' + e for e in supported)}"
        )
    return path
