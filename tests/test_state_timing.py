"""The closed-form time to a moving target state (models/timing/state.py) against Ruckig.

Ruckig with unlimited jerk computes the same second-order time-optimal profiles numerically: its
synchronised duration, each joint's own minimum duration, its blocked intervals (through
``minimum_duration``: a duration inside one gives the interval's end) and the positions its
trajectory passes (each segment's ends and velocity zeros) are the references.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import ruckig

from intercept.models.timing import position_range
from intercept.models.timing.state import (
    profile_range,
    state_duration_1,
    state_durations,
    state_profiles,
    state_time_bounds,
    synchronised_state_duration,
)

N_JOINTS = 6


def _random_state(rng, kind):
    V = rng.uniform(0.5, 4.0, N_JOINTS)
    A = rng.uniform(1.0, 20.0, N_JOINTS)
    v0 = rng.uniform(-1, 1, N_JOINTS) * V * (kind != 0)  # kind 0: from rest
    vf = rng.uniform(-1, 1, N_JOINTS) * V
    if kind == 2:
        vf = np.sign(vf) * V  # targets at +-v_max
    d = rng.normal(0.0, 1.0, N_JOINTS) * rng.choice([0.01, 0.1, 1.0, 3.0])
    if kind == 3:  # overshoot: target ahead, both velocities towards it (blocked intervals)
        d = np.sign(v0) * np.abs(d) * 0.05
        vf = np.sign(v0) * np.abs(vf)
    if kind == 4:  # must reverse: target behind the start velocity
        d = -np.sign(v0) * np.abs(d) * 0.05
    return d, v0, vf, V, A


def _ruckig(d, v0, vf, V, A, minimum_duration=None):
    n = len(d)
    otg, inp, tr = ruckig.Ruckig(n), ruckig.InputParameter(n), ruckig.Trajectory(n)
    inp.current_position = [0.0] * n
    inp.current_velocity = list(map(float, v0))
    inp.current_acceleration = [0.0] * n
    inp.target_position = list(map(float, d))
    inp.target_velocity = list(map(float, vf))
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = list(map(float, V))
    inp.max_acceleration = list(map(float, A))
    inp.max_jerk = [math.inf] * n
    inp.minimum_duration = minimum_duration
    assert otg.calculate(inp, tr) in (ruckig.Result.Working, ruckig.Result.Finished)
    return tr


@pytest.mark.parametrize("seed", range(4))
def test_durations_and_ranges_equal_ruckig(seed):
    rng = np.random.default_rng(seed)
    jumped = 0
    for k in range(750):
        d, v0, vf, V, A = _random_state(rng, k % 5)
        tr = _ruckig(d, v0, vf, V, A)
        t_min, b1, b2 = state_time_bounds(d, v0, vf, V, A)
        T = float(synchronised_state_duration(t_min[None], b1[None], b2[None])[0])
        jumped += T > t_min.max() + 1e-12
        assert T == pytest.approx(tr.duration, abs=1e-9)
        np.testing.assert_allclose(t_min, tr.independent_min_durations, rtol=0, atol=1e-9)
        lo, hi = profile_range(v0, *state_profiles(np.full(N_JOINTS, tr.duration), d, v0, vf, V, A))
        r_lo, r_hi = position_range(tr)
        np.testing.assert_allclose(lo, r_lo, rtol=0, atol=1e-7)
        np.testing.assert_allclose(hi, r_hi, rtol=0, atol=1e-7)
        # plain-Python twin: the same duration, the same verdict on a range just inside / outside
        ref = [float(x) for x in np.zeros(N_JOINTS)]
        assert state_duration_1(ref, d.tolist(), v0.tolist(), vf.tolist(), V.tolist(), A.tolist()) == pytest.approx(T, abs=1e-12)
        for pad, expect in ((1e-6, T), (-1e-6, math.inf)):
            lower, upper = (r_lo - pad).tolist(), (r_hi + pad).tolist()
            got = state_duration_1(ref, d.tolist(), v0.tolist(), vf.tolist(), V.tolist(), A.tolist(), lower, upper)
            vec = state_durations(np.zeros(N_JOINTS), d[None], vf[None], v0, V, A, np.array(lower), np.array(upper))[0]
            assert got == vec
            assert got == pytest.approx(expect, abs=1e-9) if math.isfinite(expect) else got == expect
    assert jumped >= 5  # the synchronised duration was moved past a blocked interval


@pytest.mark.parametrize("batched", ["targets", "starts"])
def test_batched_durations_with_position_limits_equal_ruckig_row_by_row(batched):
    """state_durations on a batch (one start and many targets, as a table row; many moving starts
    and one target at rest, as the carries) with position limits some rows come near and others
    stay far from: each row is Ruckig's duration where Ruckig's trajectory (started at that row's
    start) stays inside the limits to 1e-9, else inf (the rows far from the limits are cleared
    by the bound |p - d/2| <= v_max T / 2 without their profiles)."""
    rng = np.random.default_rng(11 if batched == "targets" else 12)
    lower, upper = np.full(N_JOINTS, -1.2), np.full(N_JOINTS, 1.2)
    checked = {"inf": 0, "finite": 0}
    for _ in range(40):
        V = rng.uniform(0.5, 4.0, N_JOINTS)
        A = rng.uniform(1.0, 20.0, N_JOINTS)
        m = 12
        if batched == "targets":
            q0 = rng.uniform(-1.0, 1.0, N_JOINTS)
            v0 = rng.uniform(-1, 1, N_JOINTS) * V
            Q = q0 + rng.normal(0.0, 1.0, (m, N_JOINTS)) * rng.choice([0.02, 0.3, 1.0], (m, 1))
            VF = rng.uniform(-1, 1, (m, N_JOINTS)) * V
            rows = [(q0, v0, Q[i], VF[i]) for i in range(m)]
            got = state_durations(q0, Q, VF, v0, V, A, lower, upper)
        else:
            QS = rng.uniform(-1.0, 1.0, (m, N_JOINTS))
            VS = rng.uniform(-1, 1, (m, N_JOINTS)) * V * rng.choice([0.05, 1.0], (m, 1))
            place = rng.uniform(-0.5, 0.5, N_JOINTS)
            rows = [(QS[i], VS[i], place, np.zeros(N_JOINTS)) for i in range(m)]
            got = state_durations(QS, place[None, :], np.zeros((1, N_JOINTS)), VS, V, A, lower, upper)
        for (qs, vs, qt, vt), T in zip(rows, got.tolist()):
            tr = _ruckig(qt - qs, vs, vt, V, A)
            r_lo, r_hi = position_range(tr)
            inside = bool(np.all(qs + r_lo >= lower - 1e-9) and np.all(qs + r_hi <= upper + 1e-9))
            margin = float(min(np.min(qs + r_lo - lower), np.min(upper - qs - r_hi)))
            if abs(margin) < 1e-7:
                continue  # on the limit: either verdict is the tolerance's
            if inside:
                assert T == pytest.approx(tr.duration, abs=1e-9)
                checked["finite"] += 1
            else:
                assert T == math.inf
                checked["inf"] += 1
    assert checked["inf"] >= 40 and checked["finite"] >= 40, checked


def test_blocked_intervals_equal_ruckig():
    rng = np.random.default_rng(7)
    found = 0
    for _ in range(3000):
        V, A = rng.uniform(0.5, 4.0), rng.uniform(1.0, 20.0)
        v0 = rng.uniform(-1, 1) * V
        vf = np.sign(v0) * rng.uniform(0, 1) * V
        d = np.sign(v0) * abs(rng.normal()) * rng.choice([0.01, 0.1, 0.5])
        t_min, b1, b2 = (float(x) for x in state_time_bounds(d, v0, vf, V, A))
        if math.isnan(b1):
            continue
        found += 1
        args = ([d], [v0], [vf], [V], [A])
        assert _ruckig(*args).duration == pytest.approx(t_min, abs=1e-9)
        assert t_min < b1 < b2
        # inside the interval Ruckig can only end at its right end; on both sides of it, on time
        assert _ruckig(*args, minimum_duration=0.5 * (b1 + b2)).duration == pytest.approx(b2, abs=1e-9)
        t_left = b1 - 1e-7 * (b1 - t_min)
        assert _ruckig(*args, minimum_duration=t_left).duration == pytest.approx(t_left, abs=1e-9)
        assert _ruckig(*args, minimum_duration=b2 * (1 + 1e-7)).duration == pytest.approx(b2 * (1 + 1e-7), abs=1e-9)
    assert found > 300


def test_rest_to_rest_is_the_trapezoid():
    rng = np.random.default_rng(3)
    d = rng.normal(0, 2, (500, N_JOINTS))
    V = rng.uniform(0.5, 4.0, N_JOINTS)
    A = rng.uniform(1.0, 20.0, N_JOINTS)
    dist = np.abs(d)
    trap = np.where(dist < V * V / A, 2 * np.sqrt(dist / A), dist / V + V / A)  # closed form, written here
    T = state_durations(np.zeros(N_JOINTS), d, np.zeros_like(d), None, V, A)
    np.testing.assert_allclose(T, trap.max(axis=1), rtol=0, atol=1e-12)


def test_the_duration_slope_matches_central_differences():
    """d/ds of the synchronised duration as the target state moves (state_duration_slope_1)
    against differences of the duration itself (one-sided where the deciding joint switches)."""
    from intercept.models.timing.state import state_duration_slope_1

    rng = np.random.default_rng(5)
    for k in range(1500):
        V, A = rng.uniform(0.5, 4.0, N_JOINTS), rng.uniform(1.0, 20.0, N_JOINTS)
        v0 = rng.uniform(-1, 1, N_JOINTS) * V * (k % 2 or k % 3 == 0)
        vf = rng.uniform(-0.9, 0.9, N_JOINTS) * V
        d = rng.normal(0, 1, N_JOINTS) * rng.choice([0.05, 0.5, 2.0])
        if k % 3 == 0:  # overshoot: the end of a blocked interval may decide
            d, vf = np.sign(v0) * np.abs(d) * 0.05, np.sign(v0) * np.abs(vf)
        dq, dv = rng.normal(0, 1, N_JOINTS), rng.normal(0, 1, N_JOINTS)
        zero = [0.0] * N_JOINTS

        def T(e):
            return state_duration_1(zero, (d + e * dq).tolist(), v0.tolist(), (vf + e * dv).tolist(), V.tolist(), A.tolist())

        t, slope = state_duration_slope_1(zero, d.tolist(), v0.tolist(), vf.tolist(), V.tolist(), A.tolist(),
                                          dq.tolist(), dv.tolist())
        assert t == T(0.0)
        h = 1e-7
        diffs = ((T(h) - T(-h)) / (2 * h), (T(h) - t) / h, (t - T(-h)) / h)
        assert min(abs(x - slope) for x in diffs) < 1e-4 * max(1.0, abs(slope)), (k, slope, diffs)
