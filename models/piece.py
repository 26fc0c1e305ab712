"""The arrival table's data: :class:`ArrivalTable` (t_r's curves on a grid of belt coordinates)
and :class:`Piece` (a stretch of one curve where t_r is finite and continuous)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ArrivalTable", "Piece"]


@dataclass(frozen=True)
class Piece:
    """A stretch of one curve of t_r on which it is finite and continuous.

    Attributes:
        key: the curve ``(branch label, direction)``.
        first, last: indices of its first and last table node (for an *island*, a piece lying
            between two nodes, both are the index of the node before it).
        left_out, right_out: indices of the table nodes just outside it (None where the piece
            runs to the end of the table, i.e. of the tracking window).
        lo_exact, hi_exact: its exact ends [m] where already located (islands, and ends next to a
            reach edge resolved when the table was built), else None.
        probe: a belt coordinate [m] inside an island (None for other pieces).
    """

    key: tuple
    first: int
    last: int
    left_out: int | None
    right_out: int | None
    lo_exact: float | None = None
    hi_exact: float | None = None
    probe: float | None = None

    @property
    def island(self) -> bool:
        return self.probe is not None


@dataclass
class ArrivalTable:
    """t_r's curves on a grid of belt coordinates (durations from the start, no clock offset).

    Attributes:
        s: node coordinates [m], increasing, from the window's start to its end (``s_list``:
            the same as a list; ``duration_lists``: ``durations`` as lists).
        durations: curve key -> durations [s] at the nodes (inf where the curve does not exist).
        targets: curve key -> joint targets at the nodes (n, nq) (NaN rows where absent).
        slack: curve key -> joint-limit slack at the nodes (see :meth:`ArrivalModel.slack`;
            NaN where the branch has no IK solution).
        raws: curve key -> the raw IK solutions at the nodes (n, nq) (NaN rows where absent).
        pieces: the curves' pieces, in order of their first node.
    """

    s: np.ndarray
    durations: dict
    targets: dict
    slack: dict = field(default_factory=dict)
    raws: dict = field(default_factory=dict)
    pieces: list = field(default_factory=list)
    extra_evaluations: int = 0
    #: located exact edges: (curve key, first, last, side) -> (edge [m], duration there [s] or None)
    located: dict = field(default_factory=dict)
    #: the curve's joint target at each located edge: (curve key, edge [m]) -> target
    edge_targets: dict = field(default_factory=dict)

    def __post_init__(self):
        self.s_list = self.s.tolist()
        self.node_index = {x: i for i, x in enumerate(self.s_list)}
        self.duration_lists = {k: v.tolist() for k, v in self.durations.items()}

    @property
    def evaluations(self) -> int:
        """Belt points evaluated to build the table (one IK of all branches each), with the
        point evaluations spent looking for islands between nodes."""
        return int(self.s.size) + self.extra_evaluations
