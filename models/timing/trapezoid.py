"""Shin et al.'s timing law: the closed-form trapezoidal velocity profile per joint, rest to rest,
the joints synchronised (the slowest decides); its inverse (reach in a given time) for NumPy and
CasADi, the synchronised profiles themselves, and :class:`TrapezoidTiming`."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from intercept.exceptions import InvalidInput

from ._validate import _as_float_or_array, _broadcast, _finite, _first_bad, _fmt_index, _positive_finite
from .base import TimingLaw

if TYPE_CHECKING:
    from .ruckig_ import RuckigTiming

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
            from .ruckig_ import RuckigTiming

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

