"""Robot arrival-time laws: how long the arm needs to move from one joint configuration to another.

Shin et al. (CIRA 2007) model the robot's arrival time with a trapezoidal velocity profile per
joint, the joints synchronised so that the slowest one decides. This package provides that law in
closed form (:class:`TrapezoidTiming`) and the same question answered by Ruckig
(:class:`RuckigTiming`), which adds a jerk limit and a non-zero start velocity.

Both laws answer two questions for a motion from ``q_from`` to ``q_to``:

* :meth:`TimingLaw.joint_durations`: each joint's own minimum time in [s], the joint moving alone;
* :meth:`TimingLaw.duration`: the synchronised minimum time in [s], all joints starting together
  and arriving together at rest.

The closed-form building blocks :func:`trapezoid_time` and its inverse :func:`trapezoid_reach`
(plus :func:`trapezoid_reach_casadi` for the CasADi NLP) are public too.
"""

from __future__ import annotations

from typing import Any

from intercept.exceptions import UnknownName

from .base import TimingLaw
from .ranges import outside_range, position_range
from .ruckig_ import RuckigTiming
from .trapezoid import (
    TrapezoidTiming,
    synchronised_trapezoid,
    trapezoid_reach,
    trapezoid_reach_casadi,
    trapezoid_time,
)

__all__ = [
    "TIMING_LAWS",
    "TimingLaw",
    "TrapezoidTiming",
    "RuckigTiming",
    "make_timing",
    "trapezoid_time",
    "trapezoid_reach",
    "trapezoid_reach_casadi",
    "synchronised_trapezoid",
    "position_range",
    "outside_range",
]

#: Names accepted by :func:`make_timing`.
TIMING_LAWS = ("trapezoid", "ruckig")

_LAWS: dict[str, type[TimingLaw]] = {"trapezoid": TrapezoidTiming, "ruckig": RuckigTiming}


def make_timing(name: str, v_max: Any, a_max: Any, j_max: Any = None) -> TimingLaw:
    """Build the timing law called ``name`` (one of :data:`TIMING_LAWS`).

    Args:
        name: "trapezoid" or "ruckig".
        v_max: joint velocity limits in [rad/s].
        a_max: joint acceleration limits in [rad/s^2].
        j_max: joint jerk limits in [rad/s^3], or None for unlimited jerk (required for
            "trapezoid").

    Raises:
        UnknownName: ``name`` is not a known timing law.
        InvalidInput: bad limits.
    """
    try:
        cls = _LAWS[name]
    except (KeyError, TypeError):
        raise UnknownName("timing law", name, TIMING_LAWS) from None
    return cls(v_max, a_max, j_max)
