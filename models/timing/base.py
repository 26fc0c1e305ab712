"""The timing-law interface: how long the arm takes between two joint configurations, or to a
joint target *state* (position and velocity)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any

import numpy as np

from intercept.exceptions import InvalidInput

from ._validate import _as_floats, _positive_finite
from .ranges import outside_range

if TYPE_CHECKING:
    from .ruckig_ import RuckigTiming

class TimingLaw(ABC):
    """How long a robot arm takes to move between two joint configurations.

    Attributes:
        name: the law's name, one of :data:`TIMING_LAWS`.
        v_max: joint velocity limits in [rad/s], shape ``(n,)``, read-only.
        a_max: joint acceleration limits in [rad/s^2], shape ``(n,)``, read-only.
        j_max: joint jerk limits in [rad/s^3], shape ``(n,)``, read-only; ``inf`` where the jerk
            is unlimited (it is all ``inf`` when the law was built with ``j_max=None``).
    """

    name: str = ""

    def __init__(self, v_max: Any, a_max: Any, j_max: Any = None):
        """Validate and store the limits.

        Args:
            v_max: joint velocity limits in [rad/s], each > 0 and finite.
            a_max: joint acceleration limits in [rad/s^2], each > 0 and finite, same length.
            j_max: joint jerk limits in [rad/s^3], each > 0 (``inf`` allowed), same length, or a
                scalar applied to every joint, or None for unlimited jerk.

        Raises:
            InvalidInput: a limit is not positive (and finite for ``v_max``/``a_max``), or the
                lengths differ, or there are no joints.
        """
        v = _as_floats("v_max", v_max, ndmin=1)
        a = _as_floats("a_max", a_max, ndmin=1)
        if v.ndim != 1 or v.size == 0:
            raise InvalidInput(f"v_max must be a non-empty 1-D sequence, got shape {v.shape}")
        if a.shape != v.shape:
            raise InvalidInput(
                f"a_max has shape {a.shape} but v_max has shape {v.shape}; give one per joint"
            )
        _positive_finite("v_max", v)
        _positive_finite("a_max", a)
        if j_max is None:
            j = np.full(v.shape, np.inf)
        else:
            j = _as_floats("j_max", j_max, copy=True)
            if j.ndim == 0:
                j = np.full(v.shape, float(j))
            if j.shape != v.shape:
                raise InvalidInput(
                    f"j_max has shape {j.shape} but v_max has shape {v.shape}; give one per joint,"
                    " a scalar, or None"
                )
            bad = ~(j > 0.0)  # catches NaN too; +inf is allowed
            if bad.any():
                i = int(np.argmax(bad))
                raise InvalidInput(
                    f"j_max[{i}] = {float(j[i])!r} must be positive (inf allowed) or None"
                )
        for arr in (v, a, j):
            arr.setflags(write=False)
        self.v_max: np.ndarray = v
        self.a_max: np.ndarray = a
        self.j_max: np.ndarray = j

    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return int(self.v_max.size)

    @property
    def jerk_limited(self) -> bool:
        """True if some joint has a finite jerk limit."""
        return bool(np.isfinite(self.j_max).any())

    def _check_q(self, name: str, q: Any) -> np.ndarray:
        """``q`` as a float array of shape ``(n,)`` with finite entries, else InvalidInput."""
        try:
            arr = np.asarray(q, dtype=float)  # the hot path: no extra call
        except (TypeError, ValueError, OverflowError):
            arr = _as_floats(name, q)  # raises, naming q
        if arr.shape != self.v_max.shape:
            raise InvalidInput(
                f"{name} has shape {arr.shape}, expected ({self.n_joints},) for this "
                f"{self.n_joints}-joint timing law"
            )
        if not math.isfinite(float(arr.sum())):  # fast path; the sum is NaN/inf if any entry is
            bad = ~np.isfinite(arr)
            if bad.any():
                i = int(np.argmax(bad))
                raise InvalidInput(f"{name}[{i}] = {float(arr[i])!r} must be finite")
        return arr

    @abstractmethod
    def joint_durations(self, q_from: Any, q_to: Any, v_from: Any = None) -> np.ndarray:
        """Each joint's own minimum time from ``q_from`` to ``q_to``, moving alone.

        Args:
            q_from: start configuration in [rad], shape ``(n,)``.
            q_to: goal configuration in [rad], shape ``(n,)``, reached at rest.
            v_from: start joint velocities in [rad/s], shape ``(n,)``; None means at rest.

        Returns:
            Per-joint minimum durations in [s], shape ``(n,)``.
        """

    @abstractmethod
    def duration(self, q_from: Any, q_to: Any, v_from: Any = None) -> float:
        """Synchronised minimum time in [s]: all joints start together and arrive together at rest.

        Arguments as for :meth:`joint_durations`.
        """

    def _state_law(self) -> "RuckigTiming":
        """The Ruckig law that moves this law's arm to a target *state* (position and velocity)."""
        return self  # type: ignore[return-value]

    def duration_to_state(self, q_from: Any, q_to: Any, v_to: Any, v_from: Any = None, a_to: Any = None) -> float:
        """Synchronised minimum time in [s] from ``(q_from, v_from)`` to the target *state*
        ``(q_to, v_to)``: all joints arrive together, each with its target velocity ``v_to``
        [rad/s] (zero acceleration). Ruckig's time-optimal synchronised duration; for the
        trapezoid law Ruckig with unlimited jerk (acceleration-limited profiles, which with
        ``v_to = 0`` are the trapezoids themselves). ``a_to``: a target acceleration [rad/s^2]
        for a jerk-limited law (ignored without jerk limits, where accelerations may jump).

        Raises:
            InvalidInput: bad shapes or non-finite entries, or ``|v_to|`` above ``v_max``.
            InterceptError: Ruckig could not calculate the trajectory (its Result is named).
        """
        return self._state_law()._state(q_from, q_to, v_from, v_to, None, lambda t: float(t.duration), a_to=a_to)

    def duration_to_state_within(self, q_from: Any, q_to: Any, v_to: Any, v_from: Any, lower: Any,
                                 upper: Any, a_to: Any = None) -> float:
        """:meth:`duration_to_state`, or ``inf`` if that time-optimal motion takes a joint outside
        ``[lower, upper]`` on the way (moving to a target *with* a velocity, a joint may
        overshoot or back up; Ruckig's open-source version does not take position limits;
        :func:`position_range`)."""
        def read(t):
            return math.inf if outside_range(t, lower, upper) is not None else float(t.duration)

        return self._state_law()._state(q_from, q_to, v_from, v_to, None, read, a_to=a_to)

    def trajectory_to_state(self, q_from: Any, q_to: Any, v_to: Any, v_from: Any = None,
                            duration: float | None = None, a_to: Any = None) -> Any:
        """The synchronised trajectory to ``(q_to, v_to)`` as a fresh ``ruckig.Trajectory``,
        time-optimal, or lasting at least ``duration`` [s] (Ruckig's ``minimum_duration``: the
        motion is slowed down to end then; check ``trajectory.duration``, a longer one means
        ``duration`` is not reachable exactly).

        Raises:
            InvalidInput: as :meth:`duration_to_state`, or ``duration`` not a finite number >= 0.
            InterceptError: Ruckig could not calculate the trajectory.
        """
        if duration is not None:
            duration = float(duration)
            if not (math.isfinite(duration) and duration >= 0.0):
                raise InvalidInput(f"duration = {duration!r} s must be a finite number >= 0")
        law = self._state_law()
        return law._state(q_from, q_to, v_from, v_to, duration, None, law._ruckig.Trajectory(law.n_joints), a_to=a_to)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(v_max={self.v_max.tolist()}, a_max={self.a_max.tolist()}, "
            f"j_max={None if not self.jerk_limited else self.j_max.tolist()})"
        )

