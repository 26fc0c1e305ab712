"""Tests of intercept.models.timing: closed-form trapezoid against Ruckig, inverses, C1, CasADi."""

from __future__ import annotations

import numpy as np
import pytest
import ruckig

from intercept.exceptions import InterceptError, InvalidInput, UnknownName
from intercept.models.timing import (
    TIMING_LAWS,
    RuckigTiming,
    TimingLaw,
    TrapezoidTiming,
    make_timing,
    trapezoid_reach,
    trapezoid_reach_casadi,
    trapezoid_time,
)

N = 6
# Ruckig's acceleration-limited durations agree with the closed form to ~1e-14 s absolute
# (measured max 5.9e-15 s over 30000 random joint moves; relative error up to ~4e-12 only on
# moves of microseconds). The tolerances leave room without hiding a real bug.
RTOL = 1e-12
ATOL = 1e-12  # [s], covers zero and very short moves


def random_limits(rng: np.random.Generator, n: int = N) -> tuple[np.ndarray, np.ndarray]:
    """Velocity limits in [rad/s] and acceleration limits in [rad/s^2]."""
    return rng.uniform(0.5, 4.0, n), rng.uniform(1.0, 20.0, n)


def random_distances(rng, v, a):
    """Signed distances in [rad] mixing triangular, trapezoidal and zero moves, and the regimes."""
    switch = v**2 / a
    regime = rng.integers(0, 3, v.shape)  # 0: zero, 1: triangular, 2: trapezoidal
    tri = 10.0 ** rng.uniform(-6.0, np.log10(0.999), v.shape)  # down to very short moves
    scale = np.where(regime == 1, tri, rng.uniform(1.001, 6.0, v.shape))
    d = np.where(regime == 0, 0.0, scale * switch) * rng.choice([-1.0, 1.0], v.shape)
    return d, regime


def cases(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        v, a = random_limits(rng)
        d, regime = random_distances(rng, v, a)
        q0 = rng.uniform(-3.0, 3.0, N)
        yield v, a, q0, q0 + d, regime


# ---------------------------------------------------------------------------------------------
# Closed form against Ruckig with infinite jerk
# ---------------------------------------------------------------------------------------------


def test_trapezoid_matches_ruckig_infinite_jerk_per_joint_and_synchronised():
    seen = np.zeros(3, dtype=int)
    for v, a, q0, q1, regime in cases(seed=1, count=300):
        seen += np.bincount(regime, minlength=3)
        trap = TrapezoidTiming(v, a)
        ruck = RuckigTiming(v, a)  # j_max=None: acceleration-limited
        closed = trapezoid_time(q1 - q0, v, a)
        np.testing.assert_allclose(trap.joint_durations(q0, q1), closed, rtol=0, atol=0)
        np.testing.assert_allclose(ruck.joint_durations(q0, q1), closed, rtol=RTOL, atol=ATOL)
        assert trap.duration(q0, q1) == pytest.approx(closed.max(), rel=1e-15, abs=0)
        assert ruck.duration(q0, q1) == pytest.approx(closed.max(), rel=RTOL, abs=ATOL)
    assert (seen > 100).all(), seen  # every regime (zero, triangular, trapezoidal) was exercised


def test_trapezoid_formula_regimes_by_hand():
    # v^2/a = 0.5: 0.2 rad is triangular, 2 rad is trapezoidal, 0.5 rad is the switch.
    assert trapezoid_time(0.2, 1.0, 2.0) == pytest.approx(2.0 * np.sqrt(0.1))
    assert trapezoid_time(-2.0, 1.0, 2.0) == pytest.approx(2.0 + 0.5)
    assert trapezoid_time(0.5, 1.0, 2.0) == pytest.approx(1.0)
    assert trapezoid_time(0.0, 1.0, 2.0) == 0.0
    assert isinstance(trapezoid_time(0.2, 1.0, 2.0), float)


def test_trapezoid_time_broadcasts():
    rng = np.random.default_rng(2)
    v, a = random_limits(rng)
    d = rng.uniform(-2, 2, (5, N))
    t = trapezoid_time(d, v, a)
    assert t.shape == (5, N)
    for i in range(5):
        for j in range(N):
            assert t[i, j] == trapezoid_time(d[i, j], v[j], a[j])


def test_zero_motion_takes_zero_time():
    v, a = np.ones(N), np.ones(N)
    q = np.linspace(-1, 1, N)
    for name in TIMING_LAWS:
        law = make_timing(name, v, a)
        assert law.duration(q, q) == 0.0
        np.testing.assert_array_equal(law.joint_durations(q, q), np.zeros(N))


# ---------------------------------------------------------------------------------------------
# trapezoid_reach: inverse, C1, CasADi
# ---------------------------------------------------------------------------------------------


def test_reach_inverts_time():
    rng = np.random.default_rng(3)
    for v, a, q0, q1, _ in cases(seed=3, count=100):
        d = q1 - q0
        np.testing.assert_allclose(trapezoid_reach(trapezoid_time(d, v, a), v, a), np.abs(d),
                                   rtol=1e-12, atol=1e-14)
        T = rng.uniform(0.0, 3.0, N) * 2 * v / a  # both sides of the switch 2 v/a
        np.testing.assert_allclose(trapezoid_time(trapezoid_reach(T, v, a), v, a), T,
                                   rtol=1e-12, atol=1e-14)


def test_reach_is_c1_across_the_switch():
    rng = np.random.default_rng(4)
    v, a = random_limits(rng, 50)
    Ts = 2 * v / a  # regime switch
    h = 1e-6 * Ts
    left = (trapezoid_reach(Ts, v, a) - trapezoid_reach(Ts - h, v, a)) / h
    right = (trapezoid_reach(Ts + h, v, a) - trapezoid_reach(Ts, v, a)) / h
    # One-sided differences have O(h) error from the curvature a/2 on the triangular side.
    np.testing.assert_allclose(left, v, rtol=1e-5)
    np.testing.assert_allclose(right, v, rtol=1e-5)
    # Value continuity at the switch: both branches give v^2/a.
    np.testing.assert_allclose(trapezoid_reach(Ts, v, a), v**2 / a, rtol=1e-14)
    # Central differences match the analytic derivative away from the switch.
    for T in (0.3 * Ts, 1.7 * Ts):
        fd = (trapezoid_reach(T + h, v, a) - trapezoid_reach(T - h, v, a)) / (2 * h)
        exact = np.where(T <= Ts, a * T / 2, v)
        np.testing.assert_allclose(fd, exact, rtol=1e-7)


def test_casadi_reach_equals_numpy():
    casadi = pytest.importorskip("casadi")
    rng = np.random.default_rng(5)
    v, a = random_limits(rng)
    T = casadi.SX.sym("T")
    f = casadi.Function("reach", [T], [trapezoid_reach_casadi(T, v, a)])
    df = casadi.Function("dreach", [T], [casadi.jacobian(trapezoid_reach_casadi(T, v, a), T)])
    for t in np.linspace(0.0, 3.0 * np.max(2 * v / a), 97):
        np.testing.assert_allclose(np.asarray(f(t)).ravel(), trapezoid_reach(t, v, a),
                                   rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(np.asarray(df(t)).ravel(), np.minimum(a * t / 2, v),
                                   rtol=1e-14, atol=1e-15)
    # Scalar limits give a scalar expression.
    assert trapezoid_reach_casadi(casadi.SX.sym("t"), 1.0, 2.0).shape == (1, 1)


# ---------------------------------------------------------------------------------------------
# Ruckig: finite jerk, moving start, synchronisation
# ---------------------------------------------------------------------------------------------


def test_finite_jerk_is_slower_and_tends_to_trapezoid():
    for v, a, q0, q1, _ in cases(seed=6, count=20):
        trap = TrapezoidTiming(v, a).duration(q0, q1)
        previous = np.inf
        for j in (1.0, 10.0, 1e2, 1e3, 1e4, 1e6, 1e8):
            t = RuckigTiming(v, a, j_max=j).duration(q0, q1)
            assert t >= trap * (1 - 1e-12)
            assert t <= previous * (1 + 1e-12)
            previous = t
        # The jerk phases add O(a/j) (O((d/j)^(1/3)) for very short moves): ~2e-7 s at 1e8.
        assert previous == pytest.approx(trap, rel=1e-6, abs=1e-6)


def test_finite_jerk_adds_a_over_j_when_both_limits_are_reached():
    # Textbook S-curve: if a_max and v_max are both reached, T = d/v + v/a + a/j.
    rng = np.random.default_rng(10)
    for _ in range(50):
        v, a = rng.uniform(0.5, 4.0), rng.uniform(1.0, 20.0)
        j = rng.uniform(2.0, 50.0) * a * a / v  # a is reached before v: v > a^2/j
        d = rng.uniform(1.1, 5.0) * v * (v / a + a / j)  # long enough to cruise at v
        law = RuckigTiming([v], [a], j_max=[j])
        assert law.duration([0.0], [d]) == pytest.approx(d / v + v / a + a / j, rel=1e-12)


def test_moving_start_trajectory_reaches_target_at_rest_within_limits():
    rng = np.random.default_rng(7)
    for j_max in (None, 30.0):
        for _ in range(20):
            v, a = random_limits(rng)
            q0 = rng.uniform(-2, 2, N)
            q1 = rng.uniform(-2, 2, N)
            v0 = rng.uniform(-1.0, 1.0, N) * v
            law = RuckigTiming(v, a, j_max)
            T = law.duration(q0, q1, v_from=v0)
            assert T > 0.0
            assert law.joint_durations(q0, q1, v_from=v0).max() <= T * (1 + 1e-12)
            traj = law.trajectory(q0, q1, v_from=v0)
            assert traj.duration == T
            p, vel, acc = traj.at_time(T)
            # Acceleration-limited profiles end within ~1e-13 rad of the target; jerk-limited ones
            # within ~1e-8 rad (measured max 9.9e-9 rad over 2000 random moving starts).
            np.testing.assert_allclose(p, q1, rtol=0, atol=1e-12 if j_max is None else 5e-8)
            np.testing.assert_allclose(vel, 0.0, atol=1e-9)
            p, vel, _ = traj.at_time(0.0)
            np.testing.assert_allclose(p, q0, atol=1e-12)
            np.testing.assert_allclose(vel, v0, atol=1e-12)
            for t in np.linspace(0.0, T, 200):
                _, vel, acc = traj.at_time(t)
                assert np.all(np.abs(vel) <= v * (1 + 1e-9) + 1e-12)
                assert np.all(np.abs(acc) <= a * (1 + 1e-9) + 1e-12)


def _one_dof_duration(q0, q1, v, a, j):
    otg, inp, traj = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    inp.current_position, inp.target_position = [q0], [q1]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    assert otg.calculate(inp, traj) == ruckig.Result.Working
    return traj.duration


@pytest.mark.parametrize("j_max", [None, 25.0])
def test_synchronised_duration_is_max_of_independent_one_dof_durations(j_max):
    for v, a, q0, q1, _ in cases(seed=8, count=25):
        law = RuckigTiming(v, a, j_max)
        alone = [_one_dof_duration(q0[i], q1[i], v[i], a[i], law.j_max[i]) for i in range(N)]
        np.testing.assert_allclose(law.joint_durations(q0, q1), alone, rtol=1e-12, atol=ATOL)
        assert law.duration(q0, q1) == pytest.approx(max(alone), rel=1e-12, abs=ATOL)


def test_ruckig_objects_are_reused_and_calls_do_not_interfere():
    rng = np.random.default_rng(9)
    v, a = random_limits(rng)
    law = RuckigTiming(v, a)
    otg, inp, traj = law._otg, law._inp, law._traj
    qs = rng.uniform(-2, 2, (10, 2, N))
    first = [law.duration(q0, q1) for q0, q1 in qs]
    law.duration(qs[0, 0], qs[0, 1], v_from=0.5 * v)  # a moving start in between
    assert [law.duration(q0, q1) for q0, q1 in qs] == first
    assert (law._otg, law._inp, law._traj) == (otg, inp, traj)


class _FailingOtg:
    def __init__(self, outcome):
        self.outcome = outcome

    def calculate(self, inp, traj):
        if isinstance(self.outcome, Exception):
            raise self.outcome
        return self.outcome


@pytest.mark.parametrize(
    "outcome, text",
    [
        (ruckig.Result.ErrorSynchronizationCalculation, "ErrorSynchronizationCalculation"),
        (ruckig.RuckigError("[ruckig] something odd"), "something odd"),
    ],
)
def test_ruckig_failure_raises_intercept_error_naming_the_result(outcome, text):
    law = RuckigTiming(np.ones(N), np.ones(N))
    law._otg = _FailingOtg(outcome)
    with pytest.raises(InterceptError, match=text) as info:
        law.duration(np.zeros(N), np.ones(N))
    assert not isinstance(info.value, InvalidInput)


# ---------------------------------------------------------------------------------------------
# Construction, registry, validation
# ---------------------------------------------------------------------------------------------


def test_make_timing_and_attributes():
    v, a = [1.0, 2.0], [3.0, 4.0]
    for name, cls in zip(TIMING_LAWS, (TrapezoidTiming, RuckigTiming)):
        law = make_timing(name, v, a)
        assert isinstance(law, cls) and isinstance(law, TimingLaw)
        assert law.name == name and law.n_joints == 2
        np.testing.assert_array_equal(law.v_max, v)
        np.testing.assert_array_equal(law.a_max, a)
        np.testing.assert_array_equal(law.j_max, [np.inf, np.inf])
        assert not law.jerk_limited
        with pytest.raises(ValueError):
            law.v_max[0] = 5.0  # read-only
    law = make_timing("ruckig", v, a, j_max=[10.0, np.inf])
    assert law.jerk_limited
    np.testing.assert_array_equal(law.j_max, [10.0, np.inf])
    np.testing.assert_array_equal(make_timing("ruckig", v, a, 7.0).j_max, [7.0, 7.0])


def test_unknown_timing_law():
    with pytest.raises(UnknownName, match="timing law 'bangbang'; known: trapezoid, ruckig"):
        make_timing("bangbang", [1.0], [1.0])
    with pytest.raises(KeyError):
        make_timing("Trapezoid", [1.0], [1.0])


@pytest.mark.parametrize("cls", [TrapezoidTiming, RuckigTiming])
@pytest.mark.parametrize(
    "v_max, a_max, j_max, text",
    [
        ([1.0, 0.0], [1.0, 1.0], None, r"v_max\[1\] = 0\.0"),
        ([1.0, -2.0], [1.0, 1.0], None, r"v_max\[1\] = -2\.0"),
        ([np.inf, 1.0], [1.0, 1.0], None, r"v_max\[0\] = inf"),
        ([1.0, 1.0], [np.nan, 1.0], None, r"a_max\[0\] = nan"),
        ([1.0, 1.0], [1.0], None, r"a_max has shape \(1,\)"),
        ([], [], None, "non-empty"),
        ([1.0, 1.0], [1.0, 1.0], [1.0, 0.0], r"j_max\[1\] = 0\.0"),
        ([1.0, 1.0], [1.0, 1.0], [np.nan, 1.0], r"j_max\[0\] = nan"),
        ([1.0, 1.0], [1.0, 1.0], [1.0, 1.0, 1.0], r"j_max has shape \(3,\)"),
    ],
)
def test_bad_limits(cls, v_max, a_max, j_max, text):
    with pytest.raises(InvalidInput, match=text):
        cls(v_max, a_max, j_max)


def test_trapezoid_refuses_finite_jerk_and_moving_start():
    with pytest.raises(InvalidInput, match=r"j_max\[0\] = 5\.0.*ruckig"):
        TrapezoidTiming([1.0, 1.0], [1.0, 1.0], [5.0, np.inf])
    TrapezoidTiming([1.0, 1.0], [1.0, 1.0], np.inf)  # all-infinite jerk is fine
    law = TrapezoidTiming([1.0, 1.0], [1.0, 1.0])
    assert law.duration([0, 0], [1, 1], v_from=[0.0, 0.0]) == law.duration([0, 0], [1, 1])
    for method in (law.duration, law.joint_durations):
        with pytest.raises(InvalidInput, match=r"v_from\[1\] = 0\.1.*ruckig"):
            method([0, 0], [1, 1], v_from=[0.0, 0.1])


@pytest.mark.parametrize("name", TIMING_LAWS)
@pytest.mark.parametrize(
    "q_from, q_to, v_from, text",
    [
        ([0.0, 0.0], [1.0, 1.0, 1.0], None, r"q_to has shape \(3,\), expected \(2,\)"),
        ([0.0], [1.0, 1.0], None, r"q_from has shape \(1,\)"),
        ([0.0, np.nan], [1.0, 1.0], None, r"q_from\[1\] = nan"),
        ([0.0, 0.0], [np.inf, 1.0], None, r"q_to\[0\] = inf"),
        ([0.0, 0.0], [1.0, 1.0], [0.0], r"v_from has shape \(1,\)"),
        ([0.0, 0.0], [1.0, 1.0], [np.nan, 0.0], r"v_from\[0\] = nan"),
    ],
)
def test_bad_configurations(name, q_from, q_to, v_from, text):
    law = make_timing(name, [1.0, 1.0], [1.0, 1.0])
    for method in (law.duration, law.joint_durations):
        with pytest.raises(InvalidInput, match=text):
            method(q_from, q_to, v_from)


@pytest.mark.parametrize(
    "call, text",
    [
        (lambda: trapezoid_time([0.0, np.nan], 1.0, 1.0), r"distance\[1\] = nan"),
        (lambda: trapezoid_time(1.0, [1.0, -1.0], 1.0), r"v_max\[1\] = -1\.0"),
        (lambda: trapezoid_time(1.0, 1.0, 0.0), r"a_max = 0\.0"),
        (lambda: trapezoid_reach([1.0, -0.5], 1.0, 1.0), r"T\[1\] = -0\.5 s must be >= 0"),
        (lambda: trapezoid_reach(1.0, np.inf, 1.0), r"v_max = inf"),
        (lambda: trapezoid_reach_casadi(1.0, [1.0, 0.0], 1.0), r"v_max\[1\] = 0\.0"),
    ],
)
def test_bad_function_arguments(call, text):
    with pytest.raises(InvalidInput, match=text):
        call()
