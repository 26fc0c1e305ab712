"""Assertions of the library's answers against the independent reference (:mod:`reference`).

* :func:`assert_same_t_r`: the library's t_r equals the reference's at belt points (1e-8 s, and
  unreachable at the same points, except within 1e-6 m of a jump of the reference's t_r);
* :func:`assert_plan`: a plan's answer is a valid catch of the reference's model (the tool on its
  grasp pose, the joints in their limits, the time of its target its own duration, the object
  there then, a clear hold) and no point of a scan of the reference's t_r is admissible before
  it; no answer: none is admissible at all.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from reference import Reference, reference

EDGE = 1e-6  # [m]: a belt point this close to a jump of the reference's t_r may disagree


def _jumps_near(ref: Reference, x: float, swivel=None) -> bool:
    a, b = ref.time(x - EDGE, swivel), ref.time(x + EDGE, swivel)
    if math.isinf(a) != math.isinf(b):
        return True
    return math.isfinite(a) and abs(a - b) > 1e-4


def _differences(sc, ref: Reference, xs, swivel) -> tuple[list, np.ndarray]:
    want = ref.times(xs, swivel)
    got = sc.robot_arrival_times(xs, swivel)
    bad = []
    for x, g, w in zip(xs.tolist(), got.tolist(), want.tolist()):
        if (math.isinf(g) and math.isinf(w)) or abs(g - w) <= 1e-8:
            continue
        if not _jumps_near(ref, x, swivel):
            bad.append((x, g, w))
    return bad, want


def assert_same_t_r(sc, xs, ref: Reference | None = None, swivel=None, what: str = "") -> np.ndarray:
    """The library's t_r at ``xs`` equals the reference's (returns the reference's values). A
    start configuration on the edge of a singularity's tolerance may be read either way: the
    reference's other reading is tried (and kept) where the first disagrees."""
    ref = reference(sc) if ref is None else ref
    xs = np.asarray(xs, dtype=float)
    bad, want = _differences(sc, ref, xs, swivel)
    if bad and ref.alt_start_labels is not None:
        first = ref.start_labels
        ref.use_start_labels(ref.alt_start_labels)
        ref.alt_start_labels = first
        bad2, want2 = _differences(sc, ref, xs, swivel)
        if bad2:
            ref.alt_start_labels = ref.start_labels
            ref.use_start_labels(first)
        else:
            bad, want = bad2, want2
    assert not bad, f"{what or sc.name}: t_r differs from the reference at {len(bad)} of {xs.size} points, " \
                    f"first (s, library, reference): {bad[:3]}"
    return want


def assert_targets(sc, xs, ref: Reference | None = None) -> None:
    """At each point the library's joint target is one of the reference's fastest targets."""
    ref = reference(sc) if ref is None else ref
    for x in np.asarray(xs, dtype=float).tolist():
        arr = sc.robot_arrival(x)
        ts = ref.targets(x)
        if not arr.reachable:
            assert not ts or _jumps_near(ref, x), (sc.name, x, "library: unreachable")
            continue
        best = min(t.duration for t in ts) if ts else math.inf
        close = [t for t in ts if np.max(np.abs(t.q - arr.q)) < 1e-7 and abs(t.duration - best) < 1e-8]
        assert close or _jumps_near(ref, x), (sc.name, x, arr.q.tolist(), [(t.duration, t.q.tolist()) for t in ts])


def _tool_pose(ref: Reference, q) -> pin.SE3:
    r = ref.robot
    data = r.model.createData()
    pin.framesForwardKinematics(r.model, data, np.asarray(q, dtype=float))
    return pin.SE3(data.oMf[r.fid])


def assert_plan(sc, sol, *, n: int = 201, tol: float = 1e-4, ref: Reference | None = None, compare: bool = True,
                what: str = "") -> Reference:
    """``sol`` (a plan of ``sc``) against the reference over ``n`` points of the searched window.

    ``tol``: the plan's tolerance on |t_o - t_r| [s] (a reference point earlier than the catch
    admissible by ``tol`` or more fails). ``compare``: also :func:`assert_same_t_r` on the points.
    """
    ref = reference(sc) if ref is None else ref
    name = what or sc.name
    w = ref.window()
    if w is None:
        assert not sol.found, f"{name}: a catch at {sol.s} where the object has left the window"
        return ref
    # points of the tracking window (shared by every object on the belt) from the searched window's start
    grid = np.linspace(ref.s_min, ref.s_max, n)
    xs = np.concatenate([[w[0]], grid[grid > w[0]]])
    want = assert_same_t_r(sc, xs, ref, what=name) if compare else ref.times(xs)
    t_o = np.array([ref.object_time(x) for x in xs])
    timely = want <= t_o
    hold = ref.hold > 0.0
    if not sol.found:
        for x, ok in zip(xs.tolist(), timely.tolist()):
            assert not (ok and (not hold or ref.admissible(x))), f"{name}: admissible at s = {x} under the reference, " \
                                                                f"the plan says {sol.message}"
        return ref
    s = float(sol.s)
    assert w[0] - 1e-9 <= s <= w[1] + 1e-9, f"{name}: catch at {s} outside the searched window {w}"
    M, G = _tool_pose(ref, sol.q), ref.pose(s)
    assert np.max(np.abs(M.translation - G.translation)) < 1e-9 and np.max(np.abs(M.rotation - G.rotation)) < 1e-9, \
        f"{name}: the catch's q does not put the tool on the reference's grasp pose at s = {s}"
    q = np.asarray(sol.q, dtype=float)
    r = ref.robot
    assert np.all(q >= r.lo - 1e-9) and np.all(q <= r.hi + 1e-9), f"{name}: q outside the URDF limits"
    t_q = ref.t_now + ref.duration(q)
    assert math.isfinite(t_q), f"{name}: the catch's target has no admissible motion under the reference"
    t_ref, slack = ref.time(s), 1e-9
    if not math.isfinite(t_ref):
        # a catch on an edge the library locates to 1e-9 m (at a fold the branch flags' signs are
        # not defined closer than that): the reference's t_r 1e-8 m either side
        t_ref, slack = min(ref.time(s - 1e-8), ref.time(s + 1e-8)), 1e-6
    assert math.isfinite(t_ref), f"{name}: the reference has no admissible target at the catch s = {s}"
    assert t_q >= t_ref - slack, f"{name}: the catch's time {t_q} is below the reference's t_r {t_ref}"
    assert abs(sol.object_arrival - ref.object_time(s)) < 1e-9
    if sc.catch == "velocity-matched":
        assert abs(sol.details["earliest_arrival"] - t_q) < 1e-8, (name, sol.details["earliest_arrival"], t_q)
        assert t_q <= sol.catch_time + 1e-9 and abs(sol.catch_time - ref.object_time(s)) < 1e-9
    else:
        assert abs(sol.robot_arrival - t_q) < 1e-8, f"{name}: robot_arrival {sol.robot_arrival} is not its q's time {t_q}"
        assert t_q <= sol.object_arrival + tol
        assert abs(sol.catch_time - max(t_q, ref.object_time(s))) < 1e-8
    if hold:
        why = ref.hold_violation(q, s)
        assert not why, f"{name}: the catch's hold breaks a limit under the reference: {why}"
    before = xs < s - 1e-9
    for x, g in zip(xs[before].tolist(), (t_o - want)[before].tolist()):
        if g >= tol and (not hold or ref.admissible(x, -tol)):
            raise AssertionError(f"{name}: admissible at s = {x} (by {g:.3g} s) before the catch at {s}")
    first = next((x for x, ok in zip(xs.tolist(), timely.tolist()) if ok and (not hold or ref.admissible(x))), None)
    if first is not None:  # not later than the reference's first admissible point
        assert s <= first + 1e-9 or sol.catch_time <= ref.object_time(first) + tol, (name, s, first)
    return ref
