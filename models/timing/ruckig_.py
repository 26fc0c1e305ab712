"""Ruckig as a timing law: time-optimal synchronised motion, jerk-limited or not, from a moving
start, to a target state (the module name's underscore keeps it from shadowing ``ruckig``)."""

from __future__ import annotations

import atexit
import threading
import weakref
from typing import Any

import numpy as np

from intercept.exceptions import InterceptError, InvalidInput

from .base import TimingLaw

_LIVE_RUCKIG: "weakref.WeakSet[RuckigTiming]" = weakref.WeakSet()


@atexit.register
def _release_ruckig() -> None:
    """Drop the Ruckig buffers of the laws still alive at exit (before nanobind's leak check,
    which otherwise reports them as leaked instances)."""
    for law in list(_LIVE_RUCKIG):
        law._otg = law._inp = law._traj = None


class RuckigTiming(TimingLaw):
    """Time-optimal, synchronised Ruckig motion from ``(q_from, v_from, 0)`` to ``(q_to, 0, 0)``.

    With ``j_max=None`` (or ``inf``) Ruckig computes acceleration-limited (second-order) profiles,
    which rest to rest are exactly the trapezoids of :class:`TrapezoidTiming`. With a finite jerk
    limit the profiles are seven-segment S-curves and take longer.

    A start velocity above ``v_max`` is accepted: Ruckig first brakes into the limits.

    The Ruckig calculator, input and trajectory are built once and reused under a lock, so one
    instance may serve several threads (they take turns).
    """

    name = "ruckig"

    def __init__(self, v_max: Any, a_max: Any, j_max: Any = None):
        """Args as for :class:`TimingLaw`.

        Raises:
            InvalidInput: bad limits.
        """
        import ruckig

        super().__init__(v_max, a_max, j_max)
        self._ruckig = ruckig
        n = self.n_joints
        self._otg = ruckig.Ruckig(n)  # no delta_time: offline calculation only
        self._inp = ruckig.InputParameter(n)
        self._traj = ruckig.Trajectory(n)
        self._zeros = [0.0] * n
        inp = self._inp
        inp.max_velocity = self.v_max.tolist()
        inp.max_acceleration = self.a_max.tolist()
        inp.max_jerk = self.j_max.tolist()  # inf: acceleration-limited profiles
        inp.current_acceleration = self._zeros
        inp.target_velocity = self._zeros
        inp.target_acceleration = self._zeros
        self._lock = threading.Lock()
        _LIVE_RUCKIG.add(self)

    def _calculate(self, q_from: Any, q_to: Any, v_from: Any, trajectory: Any, read=None) -> Any:
        """Ruckig's trajectory into ``trajectory``; ``read(trajectory)`` (if given) is taken
        under the same lock, as the shared trajectory buffer is overwritten by the next call."""
        q0 = self._check_q("q_from", q_from)
        q1 = self._check_q("q_to", q_to)
        v0 = self._zeros if v_from is None else self._check_q("v_from", v_from).tolist()
        with self._lock:
            out = self._calculate_locked(q0, q1, v0, trajectory)
            return out if read is None else read(out)

    def _state(self, q_from: Any, q_to: Any, v_from: Any, v_to: Any, duration: float | None, read=None,
               trajectory: Any = None, a_to: Any = None) -> Any:
        """:meth:`_calculate` to the target velocity ``v_to``, at least ``duration`` long."""
        q0 = self._check_q("q_from", q_from)
        q1 = self._check_q("q_to", q_to)
        v0 = self._zeros if v_from is None else self._check_q("v_from", v_from).tolist()
        v1 = self._check_q("v_to", v_to)
        over = np.abs(v1) > self.v_max * (1.0 + 1e-12)
        if over.any():
            j = int(np.argmax(over))
            raise InvalidInput(f"v_to[{j}] = {float(v1[j])!r} rad/s exceeds the velocity limit {float(self.v_max[j])!r} rad/s")
        trajectory = self._traj if trajectory is None else trajectory
        with self._lock:
            inp = self._inp
            inp.target_velocity = v1.tolist()
            if a_to is not None and self.jerk_limited:
                a1 = self._check_q("a_to", a_to)
                if np.any(np.abs(a1) > self.a_max * (1.0 + 1e-12)):
                    j = int(np.argmax(np.abs(a1) > self.a_max * (1.0 + 1e-12)))
                    raise InvalidInput(f"a_to[{j}] = {float(a1[j])!r} rad/s^2 exceeds the acceleration limit {float(self.a_max[j])!r}")
                inp.target_acceleration = a1.tolist()
            inp.minimum_duration = duration
            try:
                out = self._calculate_locked(q0, q1, v0, trajectory)
                return out if read is None else read(out)
            finally:
                inp.target_velocity = self._zeros
                inp.target_acceleration = self._zeros
                inp.minimum_duration = None

    def _calculate_locked(self, q0: np.ndarray, q1: np.ndarray, v0: list, trajectory: Any) -> Any:
        error = self._run(q0, q1, v0, trajectory)
        if error is not None:
            # Raised here, where no local holds a Ruckig object: a kept traceback (pytest's,
            # a caller's) must not keep Ruckig's buffers alive after exit.
            raise error[0] from error[1]
        return trajectory

    def _run(self, q0: np.ndarray, q1: np.ndarray, v0: list, trajectory: Any):
        """Ruckig's calculation into ``trajectory``; None, or ``(InterceptError, cause)``."""
        inp = self._inp
        inp.current_position = q0.tolist()
        inp.current_velocity = v0
        inp.target_position = q1.tolist()
        where = f"q_from={q0.tolist()}, q_to={q1.tolist()}, v_from={v0}"
        try:
            result = self._otg.calculate(inp, trajectory)
        except ValueError as exc:  # the bindings cannot name some error codes (e.g. -101)
            exc.__traceback__ = None
            return InterceptError(f"ruckig failed ({exc}) for {where}: check the velocity, acceleration and jerk limits"), exc
        except self._ruckig.RuckigError as exc:
            exc.__traceback__ = None
            said = " ".join(str(exc).split())  # ruckig's message spans lines; keep one
            return InterceptError(f"ruckig failed ({said[:200]}{'...' if len(said) > 200 else ''}) for {where}"), exc
        if result not in (self._ruckig.Result.Working, self._ruckig.Result.Finished):
            return InterceptError(f"ruckig returned {result} for {where}"), None
        return None

    def trajectory(self, q_from: Any, q_to: Any, v_from: Any = None) -> Any:
        """The synchronised time-optimal trajectory itself, as a fresh ``ruckig.Trajectory``.

        Sample it with ``trajectory.at_time(t)`` (position [rad], velocity [rad/s], acceleration
        [rad/s^2] lists); ``trajectory.duration`` is :meth:`duration`'s answer.

        Raises:
            InvalidInput: bad shapes or non-finite entries.
            InterceptError: Ruckig could not calculate the trajectory (its Result is named).
        """
        return self._calculate(q_from, q_to, v_from, self._ruckig.Trajectory(self.n_joints))

    def joint_durations(self, q_from: Any, q_to: Any, v_from: Any = None) -> np.ndarray:
        """Each joint's own Ruckig minimum time in [s] (``Trajectory.independent_min_durations``).

        Raises:
            InvalidInput: bad shapes or non-finite entries.
            InterceptError: Ruckig could not calculate the trajectory (its Result is named).
        """
        return self._calculate(q_from, q_to, v_from, self._traj,
                               lambda t: np.array(t.independent_min_durations, dtype=float))

    def duration(self, q_from: Any, q_to: Any, v_from: Any = None) -> float:
        """Ruckig's time-synchronised minimum duration in [s]; see :meth:`TimingLaw.duration`.

        Raises:
            InvalidInput: bad shapes or non-finite entries.
            InterceptError: Ruckig could not calculate the trajectory (its Result is named).
        """
        return self._calculate(q_from, q_to, v_from, self._traj, lambda t: float(t.duration))

