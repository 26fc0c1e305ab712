"""Tests of intercept.optim: CasADi FK against pinocchio, the NLPs against the 1-D search, every
back end against every other, constraints that act, infeasibility, and argument validation.

The endpoint NLP's reach constraint is the exact inverse of the trapezoid law the search uses,
so both must find the same catch (the search's own tolerance is 1e-4 s on |t_o - t_r|). The
trajectory NLP's piecewise-constant accelerations reproduce the trapezoid only approximately:
its catch is no earlier and approaches the search's as N grows.
"""

from __future__ import annotations

import functools
import sys

import numpy as np
import pytest

from intercept import Scenario, plan
from intercept.exceptions import InvalidInput, SolverNotFound, UnknownName
from intercept.models.robot import Robot
from intercept.optim import NLPResult, NLPStatus, available_solvers, solve_rendezvous

from reference import Reference, earliest_catch

PRESETS = ["front-begin", "front-center", "front-end", "rear-center-cw", "rear-center-ccw"]
SOLVERS = ["ipopt", "sqp-osqp"]
T_TOL = 1e-3  # [s], endpoint NLP vs search
Q_TOL = 1e-3  # [rad]


def _random_variants() -> list[tuple[str, dict]]:
    """Seeded variants of the presets: belt speed 0.3-1.2 m/s, detection position moved."""
    rng = np.random.default_rng(2007)
    out = []
    for i, base in enumerate(["front-center", "front-begin", "rear-center-cw", "front-end"]):
        d = Scenario.preset(base).to_dict()
        d["conveyor"]["speed"] = float(rng.uniform(0.3, 1.2))
        d["object"]["s_detect"] = float(d["object"]["s_detect"] + rng.uniform(-0.3, 0.1))
        d["name"] = f"{base}-random{i}"
        out.append((d["name"], d))
    return out


RANDOM = _random_variants()
CASES = PRESETS + [name for name, _ in RANDOM]


@functools.lru_cache(maxsize=None)
def scenario(name: str) -> Scenario:
    for n, d in RANDOM:
        if n == name:
            return Scenario.from_dict(d)
    return Scenario.preset(name)


@functools.lru_cache(maxsize=None)
def search(name: str):
    return plan(scenario(name), method="improved")


@functools.lru_cache(maxsize=None)
def nlp(name: str, formulation: str, solver: str, warm_start: str = "search", N: int = 40) -> NLPResult:
    return solve_rendezvous(scenario(name), formulation=formulation, solver=solver, warm_start=warm_start, N=N)


def _fk(robot, q):
    M = robot.fk(q)
    return M.translation, M.rotation


# ---------------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("robot_name", ["ur5", "irb120"])
def test_fk_matches_pinocchio(robot_name):
    from intercept.optim.kinematics import tool_fk

    robot = Robot.preset(robot_name)
    f = tool_fk(robot)
    rng = np.random.default_rng(1)
    for _ in range(300):
        q = rng.uniform(robot.q_lower, robot.q_upper)
        p, R = f(q)
        p_ref, R_ref = _fk(robot, q)
        np.testing.assert_allclose(np.array(p).ravel(), p_ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(np.array(R), R_ref, atol=1e-10, rtol=0)


def test_import_does_not_load_casadi():
    import subprocess

    code = "import sys, intercept, intercept.optim; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------------------------- endpoint
@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("solver", SOLVERS)
def test_endpoint_agrees_with_search(name, solver):
    ref = search(name)
    assert ref.found, ref.message
    res = nlp(name, "endpoint", solver)
    assert res.success, res.message
    assert res.status is NLPStatus.SOLVED
    assert abs(res.catch_time - ref.catch_time) < T_TOL
    np.testing.assert_allclose(res.q_f, ref.q, atol=Q_TOL, rtol=0)
    assert abs(res.s - ref.s) < T_TOL * scenario(name).conveyor.speed + 1e-6
    assert res.swivel == ref.swivel
    assert res.constraint_violation < 1e-6
    assert res.formulation == "endpoint" and res.solver == solver and res.warm_start == "search"
    # the answer is on the belt at the object's position at the catch time
    sc = scenario(name)
    p, R = _fk(sc.robot, res.q_f)
    target = sc.conveyor.grasp_pose(sc.object_position(res.catch_time))
    np.testing.assert_allclose(p, target.translation, atol=1e-6)
    np.testing.assert_allclose(R, target.rotation, atol=1e-6)


@pytest.mark.parametrize("name", ["front-center", "rear-center-ccw", "front-end", RANDOM[0][0]])
@pytest.mark.parametrize("solver", SOLVERS)
def test_cold_start_reaches_the_same_catch(name, solver):
    ref = search(name)
    res = nlp(name, "endpoint", solver, "cold")
    assert res.success, res.message
    assert res.warm_start == "cold"
    assert abs(res.catch_time - ref.catch_time) < T_TOL
    np.testing.assert_allclose(res.q_f, ref.q, atol=Q_TOL, rtol=0)


@pytest.mark.parametrize("name", CASES)
def test_backends_agree_endpoint(name):
    a, b = nlp(name, "endpoint", "ipopt"), nlp(name, "endpoint", "sqp-osqp")
    assert a.success and b.success
    assert abs(a.catch_time - b.catch_time) < 1e-6
    np.testing.assert_allclose(a.q_f, b.q_f, atol=1e-5, rtol=0)


# ---------------------------------------------------------------------------------- trajectory
def _check_trajectory(sc: Scenario, res: NLPResult):
    tr = res.trajectory
    robot = sc.robot
    q, qd, qdd, t = tr["q"], tr["qdot"], tr["qddot"], tr["t"]
    N = qdd.shape[0]
    assert q.shape == (N + 1, robot.nq) and qd.shape == (N + 1, robot.nq) and t.shape == (N + 1,)
    assert abs(t[0] - sc.t_now) < 1e-12 and abs(t[-1] - res.catch_time) < 1e-12
    eps = 1e-7
    assert np.all(np.abs(qdd) <= robot.a_max + eps)
    assert np.all(np.abs(qd) <= robot.v_max + eps)
    assert np.all(q >= robot.q_lower - eps) and np.all(q <= robot.q_upper + eps)
    np.testing.assert_allclose(q[0], sc.q0, atol=1e-9)
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-7)
    # the samples are an exact integration of the piecewise-constant accelerations
    h = np.diff(t)[:, None]
    np.testing.assert_allclose(q[1:], q[:-1] + h * qd[:-1] + 0.5 * h**2 * qdd, atol=1e-7)
    np.testing.assert_allclose(qd[1:], qd[:-1] + h * qdd, atol=1e-7)
    # ends on the belt point, where the object is at the catch
    p, _ = _fk(robot, q[-1])
    np.testing.assert_allclose(p, sc.conveyor.grasp_position(sc.object_position(res.catch_time)), atol=1e-6)
    np.testing.assert_allclose(q[-1], res.q_f, atol=0)
    if sc.swivel != "any" or res.swivel in ("cw", "ccw"):
        sign = robot.base_axis_sign * (1.0 if res.swivel == "ccw" else -1.0)
        assert np.all(sign * qd[:, 0] >= -1e-7)


@pytest.mark.parametrize("name", PRESETS + [RANDOM[0][0], RANDOM[2][0]])
def test_trajectory_close_to_search_and_converges_with_N(name):
    ref = search(name)
    coarse = nlp(name, "trajectory", "ipopt", N=40)
    fine = nlp(name, "trajectory", "ipopt", N=80)
    for res in (coarse, fine):
        assert res.success, res.message
        assert res.catch_time >= ref.catch_time - T_TOL  # no better than the exact trapezoid
        assert res.catch_time <= ref.catch_time * 1.01
        _check_trajectory(scenario(name), res)
    assert fine.catch_time <= coarse.catch_time + 1e-6
    assert fine.catch_time - ref.catch_time <= max(coarse.catch_time - ref.catch_time, 0.0) + T_TOL


@pytest.mark.parametrize("name", ["front-center", "rear-center-cw"])
def test_trajectory_cold_start(name):
    res = nlp(name, "trajectory", "ipopt", "cold")
    assert res.success and res.warm_start == "cold"
    assert abs(res.catch_time - nlp(name, "trajectory", "ipopt").catch_time) < 1e-6


@pytest.mark.parametrize("name", ["front-center", "rear-center-cw", "front-end"])
def test_backends_agree_trajectory(name):
    a = nlp(name, "trajectory", "ipopt", N=20)
    b = nlp(name, "trajectory", "sqp-osqp", N=20)
    assert a.success and b.success, (a.message, b.message)
    assert abs(a.catch_time - b.catch_time) < 1e-5
    np.testing.assert_allclose(a.q_f, b.q_f, atol=1e-4, rtol=0)


# ---------------------------------------------------------------------------------- constraints act
@pytest.mark.parametrize("formulation", ["endpoint", "trajectory"])
def test_swivel_direction_constraint_acts(formulation):
    cw = nlp("rear-center-cw", formulation, "ipopt")
    ccw = nlp("rear-center-ccw", formulation, "ipopt")
    assert cw.success and ccw.success
    assert cw.swivel == "cw" and ccw.swivel == "ccw"
    # the earliest catch of each direction from the reference (tests/reference.py: its own IK,
    # turning rule and trapezoid); the endpoint NLP is exact (to its solver's tolerance, ~1e-9),
    # the trajectory NLP within 1 % of the motion (its piecewise-constant accelerations)
    for got, name in ((cw, "rear-center-cw"), (ccw, "rear-center-ccw")):
        s_ref, T_ref, _ = earliest_catch(Reference.of(scenario(name)))
        motion = T_ref - scenario(name).t_now
        if formulation == "endpoint":
            assert abs(got.s - s_ref) < 1e-6 and abs(got.catch_time - T_ref) < 1e-6, (name, got.s, s_ref)
        else:
            assert abs(got.catch_time - T_ref) < 0.01 * motion and abs(got.s - s_ref) < 0.01 * motion * scenario(name).conveyor.speed, name
    assert ccw.catch_time > cw.catch_time + 0.1
    q0 = scenario("rear-center-ccw").q0
    sign = scenario("rear-center-ccw").robot.base_axis_sign
    assert sign * (ccw.q_f[0] - q0[0]) > 0  # moved counter-clockwise
    assert sign * (cw.q_f[0] - q0[0]) < 0
    # "any" picks the faster direction
    both = nlp("rear-center", formulation, "ipopt") if formulation == "endpoint" else None
    if both is not None:
        assert both.swivel == "cw" and abs(both.catch_time - cw.catch_time) < 1e-9


def _narrowed(name: str, joint: int, lower: float | None = None, upper: float | None = None) -> Scenario:
    sc = scenario(name)
    r = sc.robot
    lo, hi = r.q_lower.copy(), r.q_upper.copy()
    if lower is not None:
        lo[joint] = lower
    if upper is not None:
        hi[joint] = upper
    robot = Robot(r.model, r.tool_frame, a_max=r.a_max, v_max=r.v_max, q_lower=lo, q_upper=hi, name=r.name + "-narrow")
    return Scenario(robot, sc.conveyor, sc.obj, sc.q0, t_now=sc.t_now, swivel=sc.swivel, timing=sc.timing, name=name + "-narrow")


def test_tightened_joint_limit_changes_the_answer():
    # front-center turns the base ccw from -0.245 to ~0.222 rad; cap it at 0.1 rad
    name = "front-center"
    base = nlp(name, "endpoint", "ipopt")
    sc = _narrowed(name, 0, upper=0.1)
    ref = plan(sc)
    for formulation in ("endpoint", "trajectory"):
        res = solve_rendezvous(sc, formulation=formulation, solver="ipopt")
        assert res.success, res.message
        assert res.q_f[0] <= 0.1 + 1e-7
        assert res.catch_time > base.catch_time + 1e-3
        if formulation == "endpoint":
            assert ref.found and abs(res.catch_time - ref.catch_time) < T_TOL
        else:
            _check_trajectory(sc, res)
            assert np.all(res.trajectory["q"][:, 0] <= 0.1 + 1e-7)


# ---------------------------------------------------------------------------------- no solution
@pytest.mark.parametrize("formulation", ["endpoint", "trajectory"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_too_fast_is_infeasible(formulation, solver):
    res = solve_rendezvous(Scenario.preset("too-fast"), formulation=formulation, solver=solver, N=40)
    assert not res.success and not res.found
    assert res.status is NLPStatus.INFEASIBLE
    assert res.catch_time is None and res.s is None and res.q_f is None and res.trajectory is None
    assert res.last_iterate is not None  # still inspectable
    assert res.warm_start == "cold"  # the search found nothing to start from


def test_object_already_gone_is_infeasible():
    d = Scenario.preset("front-center").to_dict()
    d["t_now"] = 10.0
    res = solve_rendezvous(Scenario.from_dict(d))
    assert res.status is NLPStatus.INFEASIBLE and not res.success


# ---------------------------------------------------------------------------------- validation
def test_validation():
    sc = scenario("front-center")
    with pytest.raises(UnknownName):
        solve_rendezvous(sc, formulation="collocation")
    with pytest.raises(SolverNotFound, match="found solvers"):
        solve_rendezvous(sc, solver="snopt")
    with pytest.raises(UnknownName):
        solve_rendezvous(sc, warm_start="hot")
    for bad in (1, 0, 2.5, True):
        with pytest.raises(InvalidInput):
            solve_rendezvous(sc, formulation="trajectory", N=bad)
    with pytest.raises(InvalidInput):
        solve_rendezvous(sc, formulation="endpoint", match_belt_velocity=True)
    with pytest.raises(InvalidInput):
        solve_rendezvous("front-center")
    assert set(SOLVERS) <= set(available_solvers())


def test_result_is_frozen_and_serialisable():
    import dataclasses
    import json

    res = nlp("front-center", "trajectory", "ipopt")
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.catch_time = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        res.q_f[0] = 0.0
    json.dumps(res.to_dict())


def test_match_belt_velocity():
    sc = scenario("front-center")
    res = solve_rendezvous(sc, formulation="trajectory", N=40, match_belt_velocity=True)
    assert res.success, res.message
    from intercept.optim.kinematics import tool_fk
    import casadi as ca

    q = ca.SX.sym("q", sc.robot.nq)
    J = ca.Function("J", [q], [ca.jacobian(tool_fk(sc.robot)(q)[0], q)])
    v_tool = np.array(J(res.q_f)) @ res.trajectory["qdot"][-1]
    np.testing.assert_allclose(v_tool, sc.conveyor.speed * sc.conveyor.direction, atol=1e-6)


# ---------------------------------------------------------------------------------- fatrop
needs_fatrop = pytest.mark.skipif("fatrop" not in available_solvers(), reason="this CasADi has no fatrop plugin")


@needs_fatrop
@pytest.mark.parametrize("name", PRESETS)
def test_fatrop_agrees_with_ipopt_trajectory(name):
    a = nlp(name, "trajectory", "ipopt")
    b = nlp(name, "trajectory", "fatrop")
    assert a.success and b.success, (a.message, b.message)
    assert b.status is NLPStatus.SOLVED and b.return_status.split(";")[0] in ("Success", "StopAtAcceptablePoint")
    assert abs(a.catch_time - b.catch_time) < 1e-4
    assert abs(a.catch_time - b.catch_time) <= 1e-5 * a.catch_time
    np.testing.assert_allclose(a.q_f, b.q_f, atol=1e-4, rtol=0)
    assert b.swivel == a.swivel and b.solver == "fatrop"
    _check_trajectory(scenario(name), b)


@needs_fatrop
@pytest.mark.parametrize("name", PRESETS)
def test_fatrop_agrees_with_ipopt_endpoint(name):
    # the endpoint NLP has no stages: fatrop solves it as one stage (N = 0)
    a, b = nlp(name, "endpoint", "ipopt"), nlp(name, "endpoint", "fatrop")
    assert a.success and b.success, (a.message, b.message)
    assert abs(a.catch_time - b.catch_time) < 1e-6
    np.testing.assert_allclose(a.q_f, b.q_f, atol=1e-5, rtol=0)


@needs_fatrop
@pytest.mark.parametrize("formulation", ["endpoint", "trajectory"])
def test_fatrop_too_fast_is_not_a_catch(formulation):
    res = solve_rendezvous(Scenario.preset("too-fast"), formulation=formulation, solver="fatrop", N=40)
    assert not res.success and not res.found
    assert res.status is NLPStatus.INFEASIBLE  # fatrop's LocalInfeasibility
    assert res.catch_time is None and res.s is None and res.q_f is None and res.trajectory is None
    assert res.last_iterate is not None


@needs_fatrop
def test_fatrop_iteration_limit_is_not_a_solution(monkeypatch):
    from intercept.optim.fatrop_ import BACKEND

    base = BACKEND.options

    def short(nlp_):
        opts = base(nlp_)
        return {**opts, "fatrop": {**opts["fatrop"], "max_iter": 3}}

    from intercept.optim import cache

    monkeypatch.setattr(BACKEND, "options", short)
    cache.clear()  # the built NLPs keep the options they were built with
    try:
        res = solve_rendezvous(scenario("front-center"), formulation="trajectory", solver="fatrop")
    finally:
        cache.clear()
    assert not res.success and res.status is NLPStatus.MAX_ITERATIONS
    assert res.catch_time is None and "MaxIterExceeded" in res.return_status


@needs_fatrop
def test_fatrop_stage_structure_is_checked():
    import dataclasses

    from intercept.optim.fatrop_ import BACKEND
    from intercept.optim.trajectory import build_trajectory

    sc = scenario("front-center")
    tn = build_trajectory(sc.robot, N=10)
    st = tn.stage_structure
    assert st["N"] == 10 and len(st["nx"]) == len(st["nu"]) == len(st["ng"]) == 11
    assert sum(st["nx"]) + sum(st["nu"]) == tn.x.shape[0]
    assert sum(st["nx"][1:]) + sum(st["ng"]) == tn.g.shape[0]
    opts = BACKEND.options(tn)
    assert opts["structure_detection"] == "manual" and opts["N"] == 10
    bad = dataclasses.replace(tn, stage_structure={**st, "ng": [0] * 11})
    with pytest.raises(InvalidInput, match="stage structure"):
        BACKEND.options(bad)
