"""Robot arrival-time laws: how long the arm needs to move from one joint configuration to another.

Shin et al. (CIRA 2007) model the robot's arrival time with a trapezoidal velocity profile per
joint, the joints synchronised so that the slowest one decides. This module provides that law in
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

import atexit
import math
import threading
import weakref
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from intercept.exceptions import InterceptError, InvalidInput, UnknownName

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
]

#: Names accepted by :func:`make_timing`.
TIMING_LAWS = ("trapezoid", "ruckig")


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _first_bad(mask: np.ndarray) -> tuple[int, ...]:
    """Index (as a tuple) of the first True entry of ``mask``."""
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _fmt_index(name: str, index: tuple[int, ...]) -> str:
    return f"{name}[{', '.join(map(str, index))}]" if index else name


def _as_floats(name: str, value: Any, *, ndmin: int = 0, copy: bool = False) -> np.ndarray:
    """``value`` as a float array, or :class:`InvalidInput` naming ``name`` if it is not numbers
    (strings, ragged nesting, None entries, integers too large for a float)."""
    if isinstance(value, (str, bytes)):
        raise InvalidInput(f"{name} must be numbers, got {type(value).__name__}: {_brief(value)}")
    try:
        if copy or ndmin:
            return np.array(value, dtype=float, ndmin=ndmin)
        return np.asarray(value, dtype=float)
    except OverflowError:
        raise InvalidInput(f"{name} holds a number too large for a float: {_brief(value)}") from None
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be numbers, got {_brief(value)}") from None


def _brief(value: Any) -> str:
    """A short repr for a message (integers too long to print are summarised)."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond sys.get_int_max_str_digits()
        text = f"<{type(value).__name__} too large to print>"
    return text if len(text) <= 80 else text[:77] + "..."


def _broadcast(*named: "tuple[str, np.ndarray]") -> None:
    """:class:`InvalidInput` if the arrays do not broadcast together (names and shapes given)."""
    try:
        np.broadcast_shapes(*(arr.shape for _, arr in named))
    except ValueError:
        shapes = ", ".join(f"{name} {arr.shape}" for name, arr in named)
        raise InvalidInput(f"shapes do not broadcast together: {shapes}") from None


def _positive_finite(name: str, value: Any) -> np.ndarray:
    """``value`` as a float array, every entry > 0 and finite, else :class:`InvalidInput`."""
    arr = _as_floats(name, value)
    bad = ~(np.isfinite(arr) & (arr > 0.0))
    if bad.any():
        idx = _first_bad(bad) if arr.ndim else ()
        raise InvalidInput(
            f"{_fmt_index(name, idx)} = {float(arr[idx])!r} must be positive and finite"
        )
    return arr


def _finite(name: str, value: Any) -> np.ndarray:
    arr = _as_floats(name, value)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = _first_bad(bad) if arr.ndim else ()
        raise InvalidInput(f"{_fmt_index(name, idx)} = {float(arr[idx])!r} must be finite")
    return arr


def _as_float_or_array(x: np.ndarray) -> "np.ndarray | float":
    return float(x) if np.ndim(x) == 0 else x


# --------------------------------------------------------------------------------------------
# Closed-form trapezoid
# --------------------------------------------------------------------------------------------


def _trapezoid_time(distance: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Unchecked :func:`trapezoid_time` on float arrays (the hot-loop version)."""
    d = np.abs(distance)
    # np.where evaluates both branches; v / a may overflow for a tiny a, when the profile is
    # triangular anyway (and sqrt(d) / sqrt(a) does not overflow where sqrt(d / a) would).
    with np.errstate(over="ignore"):
        triangular = d < v * v / a
        return np.where(triangular, 2.0 * np.sqrt(d) / np.sqrt(a), d / v + v / a)


def trapezoid_time(distance: Any, v_max: Any, a_max: Any) -> "np.ndarray | float":
    """Minimum rest-to-rest time of one joint under a velocity and an acceleration limit.

    The profile is triangular when ``|distance| < v_max**2 / a_max`` (the velocity limit is never
    reached), with ``T = 2 * sqrt(|distance| / a_max)``, and trapezoidal otherwise, with
    ``T = |distance| / v_max + v_max / a_max``. The two branches meet at
    ``|distance| = v_max**2 / a_max`` (``T = 2 v_max / a_max``), so ``T`` is continuous.

    Args:
        distance: signed joint displacement in [rad]; only its magnitude matters.
        v_max: velocity limit in [rad/s], > 0 and finite.
        a_max: acceleration limit in [rad/s^2], > 0 and finite.

    The three arguments broadcast with numpy rules (e.g. distances of shape ``(m, n)`` against
    limits of shape ``(n,)`` for ``n`` joints).

    Returns:
        The minimum time in [s]: a float if every argument is a scalar, else an array of the
        broadcast shape.

    Raises:
        InvalidInput: a distance is not finite, or a limit is not positive and finite.
    """
    d = _finite("distance", distance)
    v = _positive_finite("v_max", v_max)
    a = _positive_finite("a_max", a_max)
    _broadcast(("distance", d), ("v_max", v), ("a_max", a))
    return _as_float_or_array(_trapezoid_time(d, v, a))


def trapezoid_reach(T: Any, v_max: Any, a_max: Any) -> "np.ndarray | float":
    """The largest distance a rest-to-rest trapezoidal profile covers in time ``T``.

    This inverts :func:`trapezoid_time`: ``a_max T^2 / 4`` for ``T <= 2 v_max / a_max``
    (triangular), else ``v_max T - v_max^2 / a_max``. It is continuously differentiable in ``T``
    (both branches have value ``v_max^2 / a_max`` and slope ``v_max`` at the switch), which is what
    a gradient-based NLP needs.

    Args:
        T: available time in [s], >= 0 and finite.
        v_max: velocity limit in [rad/s], > 0 and finite.
        a_max: acceleration limit in [rad/s^2], > 0 and finite.

    Arguments broadcast with numpy rules.

    Returns:
        The reachable distance in [rad] (>= 0): a float if every argument is a scalar, else an
        array of the broadcast shape.

    Raises:
        InvalidInput: ``T`` is negative or not finite, or a limit is not positive and finite.
    """
    t = _finite("T", T)
    if (t < 0.0).any():
        idx = _first_bad(t < 0.0) if t.ndim else ()
        raise InvalidInput(f"{_fmt_index('T', idx)} = {float(t[idx])!r} s must be >= 0")
    v = _positive_finite("v_max", v_max)
    a = _positive_finite("a_max", a_max)
    _broadcast(("T", t), ("v_max", v), ("a_max", a))
    return _as_float_or_array(np.where(t * a <= 2.0 * v, 0.25 * a * t * t, v * t - v * v / a))


def trapezoid_reach_casadi(T: Any, v_max: Any, a_max: Any) -> Any:
    """:func:`trapezoid_reach` as a CasADi expression, for use inside an NLP.

    Args:
        T: available time in [s]: a CasADi ``SX``/``MX``/``DM`` (scalar or column) or a number.
        v_max: velocity limit in [rad/s]: numbers (scalar or length ``n``) or a CasADi expression.
        a_max: acceleration limit in [rad/s^2], like ``v_max``.

    Returns:
        A CasADi expression for the reachable distance in [rad], element-wise (a scalar ``T``
        against ``n`` limits gives an ``(n, 1)`` column). Built with ``casadi.if_else``; the
        expression is C1 in ``T``. Numeric limits are validated; symbolic ones cannot be, and
        ``T >= 0`` is the NLP's job to impose.

    Raises:
        InvalidInput: a numeric limit is not positive and finite.
    """
    import casadi  # heavy optional import: only when an NLP is being built

    def _limit(name: str, value: Any) -> Any:
        if isinstance(value, (casadi.SX, casadi.MX)):
            return value
        arr = _positive_finite(name, value)
        return float(arr) if arr.ndim == 0 else casadi.DM(arr.reshape(-1, 1))

    v = _limit("v_max", v_max)
    a = _limit("a_max", a_max)
    return casadi.if_else(T * a <= 2 * v, a * T**2 / 4, v * T - v**2 / a)


def synchronised_trapezoid(q_from: Any, q_to: Any, duration: float, v_max: Any, a_max: Any, tau: Any):
    """Per-joint trapezoids from rest at ``q_from`` to rest at ``q_to`` [rad], all ending at
    ``duration`` [s]: each joint accelerates at its own ``a_max`` to the cruise velocity that makes
    it arrive exactly then (``v = (a T - sqrt(a^2 T^2 - 4 a d)) / 2 <= v_max`` when ``duration``
    is at least the joint's own trapezoid time; a joint given less time gets the triangle with the
    acceleration it needs, ``4 d / T^2``, above its limit: callers pass the synchronised time).

    Args:
        tau: times [s] since the start, any shape, clipped to ``[0, duration]``.

    Returns:
        ``(q, qd, qdd)``, each of shape ``tau.shape + (n,)``: positions [rad], velocities
        [rad/s], accelerations [rad/s^2] (the acceleration at a switch instant is the one after it).
    """
    q0 = np.asarray(q_from, dtype=float).reshape(-1)
    q1 = np.asarray(q_to, dtype=float).reshape(-1)
    vm = np.broadcast_to(np.asarray(v_max, dtype=float), q0.shape)
    am = np.broadcast_to(np.asarray(a_max, dtype=float), q0.shape)
    T = max(float(duration), 0.0)
    t = np.clip(np.asarray(tau, dtype=float), 0.0, T)[..., None]
    d = np.abs(q1 - q0)
    sgn = np.sign(q1 - q0)
    a = am.copy()
    if T > 0.0:
        disc = (a * T) ** 2 - 4.0 * a * d
        v = 0.5 * (a * T - np.sqrt(np.maximum(disc, 0.0)))
        # less time than the joint's own trapezoid needs (no real cruise velocity, or one above
        # v_max): the triangle with the acceleration it takes, above the limit
        # (a joint whose own time is the duration itself lands on v_max up to rounding: that is
        # no shortage, its cruise velocity is v_max)
        slack = 1e-9 * np.maximum(1.0, (a * T) ** 2)
        short = (disc < -slack) | (v > vm * (1.0 + 1e-9))
        a = np.where(short, 4.0 * d / T**2, a)
        v = np.where(short, 0.5 * a * T, np.minimum(v, vm))
    else:
        v = np.zeros_like(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(a > 0.0, v / a, 0.0)
    rise = t < ta
    fall = t > T - ta
    pos = np.where(rise, 0.5 * a * t**2, np.where(fall, d - 0.5 * a * (T - t) ** 2, 0.5 * a * ta**2 + v * (t - ta)))
    vel = np.where(rise, a * t, np.where(fall, a * (T - t), v))
    acc = np.where(rise, a, np.where(fall, -a, 0.0))
    pos = np.where(d > 0.0, pos, 0.0)
    vel = np.where(d > 0.0, vel, 0.0)
    acc = np.where(d > 0.0, acc, 0.0)
    at_end = t >= T
    pos = np.where(at_end, d, pos)  # exactly the target at the end
    vel = np.where(at_end, 0.0, vel)
    acc = np.where(at_end, 0.0, acc)
    return q0 + sgn * pos, sgn * vel, sgn * acc


# --------------------------------------------------------------------------------------------
# Timing laws
# --------------------------------------------------------------------------------------------


def position_range(trajectory: Any) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's lowest and highest position [rad] along a ``ruckig.Trajectory``, exactly,
    from its profiles (per segment the position is a cubic in time: its ends and the zeros of the
    velocity inside it). Ruckig's own ``position_extrema`` misses interior extrema in some
    profiles (pantor/ruckig#215, fixed only in Ruckig Pro)."""
    lows, highs = [], []
    for per_dof in zip(*trajectory.profiles):  # sections x DOFs -> per DOF, its sections
        lo = hi = None
        for prof in per_dof:
            for seg in (prof.brake, prof):
                ts, ps, vs, accs, js = list(seg.t), list(seg.p), list(seg.v), list(seg.a), list(seg.j)
                for k, T in enumerate(ts):
                    if not T > 0.0:
                        continue
                    p0, v0, a0, j0 = ps[k], vs[k], accs[k], js[k]
                    taus = [0.0, T]
                    if j0 != 0.0:
                        disc = a0 * a0 - 2.0 * j0 * v0
                        if disc >= 0.0:
                            r = math.sqrt(disc)
                            taus += [(-a0 + r) / j0, (-a0 - r) / j0]
                    elif a0 != 0.0:
                        taus.append(-v0 / a0)
                    for tau in taus:
                        if 0.0 <= tau <= T:
                            x = p0 + tau * (v0 + tau * (0.5 * a0 + tau * j0 / 6.0))
                            lo = x if lo is None or x < lo else lo
                            hi = x if hi is None or x > hi else hi
            if lo is None:  # a zero-length motion
                lo = hi = float(list(prof.p)[-1])
        lows.append(lo)
        highs.append(hi)
    return np.array(lows, dtype=float), np.array(highs, dtype=float)


def outside_range(trajectory: Any, lower: Any, upper: Any, tol: float = 1e-9):
    """The first joint a ``ruckig.Trajectory`` takes outside ``[lower, upper]`` (beyond ``tol``),
    as ``(joint index, lowest, highest position)`` (:func:`position_range`), or None."""
    pmin, pmax = position_range(trajectory)
    bad = np.nonzero((pmin < np.asarray(lower) - tol) | (pmax > np.asarray(upper) + tol))[0]
    if not bad.size:
        return None
    j = int(bad[0])
    return j, float(pmin[j]), float(pmax[j])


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


class TrapezoidTiming(TimingLaw):
    """Shin et al.'s law: a closed-form trapezoidal velocity profile per joint, rest to rest.

    The synchronised duration is the slowest joint's time (the other joints are slowed down to
    arrive with it). Jerk is unlimited and the arm starts at rest; for anything else use
    :class:`RuckigTiming`.
    """

    name = "trapezoid"

    def __init__(self, v_max: Any, a_max: Any, j_max: Any = None):
        """Args as for :class:`TimingLaw`; ``j_max`` must be None or all ``inf``.

        Raises:
            InvalidInput: bad limits, or a finite jerk limit (this law cannot honour it).
        """
        super().__init__(v_max, a_max, j_max)
        # Per-joint constants as Python floats for the scalar loop in duration().
        self._consts = [
            (v * v / a, 1.0 / a, 1.0 / v, v / a)
            for v, a in zip(self.v_max.tolist(), self.a_max.tolist())
        ]
        if self.jerk_limited:
            i = int(np.argmax(np.isfinite(self.j_max)))
            raise InvalidInput(
                f"j_max[{i}] = {float(self.j_max[i])!r} is finite but the trapezoid law has "
                "unlimited jerk; pass j_max=None or use make_timing('ruckig', ...)"
            )

    def _state_law(self) -> "RuckigTiming":
        law = getattr(self, "_ruckig2", None)
        if law is None:  # second-order Ruckig: the same limits, unlimited jerk
            law = self._ruckig2 = RuckigTiming(self.v_max, self.a_max, None)
        return law

    def _check_rest(self, v_from: Any) -> None:
        if v_from is None:
            return
        v = self._check_q("v_from", v_from)
        if v.any():
            i = int(np.argmax(v != 0.0))
            raise InvalidInput(
                f"v_from[{i}] = {float(v[i])!r} rad/s: the trapezoid law starts at rest; "
                "use make_timing('ruckig', ...) for a moving start"
            )

    def joint_durations(self, q_from: Any, q_to: Any, v_from: Any = None) -> np.ndarray:
        """Per-joint closed-form trapezoid times in [s]; see :meth:`TimingLaw.joint_durations`.

        Raises:
            InvalidInput: bad shapes or non-finite entries, or a non-zero ``v_from``.
        """
        q0 = self._check_q("q_from", q_from)
        q1 = self._check_q("q_to", q_to)
        self._check_rest(v_from)
        return _trapezoid_time(q1 - q0, self.v_max, self.a_max)

    def duration(self, q_from: Any, q_to: Any, v_from: Any = None) -> float:
        """The slowest joint's trapezoid time in [s]; see :meth:`TimingLaw.duration`.

        Raises:
            InvalidInput: bad shapes or non-finite entries, or a non-zero ``v_from``.
        """
        q0 = self._check_q("q_from", q_from)
        q1 = self._check_q("q_to", q_to)
        self._check_rest(v_from)
        # Same formula as _trapezoid_time; a Python loop beats numpy's per-call overhead at n ~ 6.
        worst = 0.0
        for d, (switch, inv_a, inv_v, v_over_a) in zip(np.abs(q1 - q0).tolist(), self._consts):
            t = 2.0 * math.sqrt(d * inv_a) if d < switch else d * inv_v + v_over_a
            if t > worst:
                worst = t
        return worst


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
