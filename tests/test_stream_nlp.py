"""The cycle policy's catch point against the two-phase CasADi NLP (approach and carry, the catch
point free, the cycle end least), on the presets: at rest the NLP is exact for the trapezoid law
(the same cycle end to 1e-5 s, never sooner); velocity-matched with a 0.2 s hold its
piecewise-constant accelerations are slightly slower (never sooner, within 1 % of the cycle)."""

from __future__ import annotations

import pytest

from intercept import Scenario

pytest.importorskip("casadi")

from intercept.stream.crosscheck import cross_check  # noqa: E402


@pytest.mark.parametrize("name", ["front-center", "front-end", "rear-center", "rear-center-any-branch"])
def test_at_rest_cycle_catch_equals_the_nlp(name):
    r = cross_check(Scenario.preset(name))
    assert r["solved"] >= 1 and r["nlp_warm"]["success"], r
    assert r["agree"]
    assert abs(r["difference"]) < 1e-5, r  # the model's catch is the NLP's optimum
    assert abs(r["nlp"]["s"] - r["model"]["s"]) < 1e-3


def test_velocity_matched_cycle_catch_is_not_beaten_by_the_nlp():
    sc = Scenario.preset("front-center").replace(catch="velocity-matched", grasp_hold=0.2)
    r = cross_check(sc, N=20)
    assert r["nlp_warm"]["success"], r
    span = r["model"]["cycle_end"] - sc.t_now
    assert -1e-3 <= r["difference"] <= 0.01 * span, r
    assert abs(r["nlp"]["s"] - r["model"]["s"]) < 0.02
