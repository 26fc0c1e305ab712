"""Shared fixtures: the scenario catalogue, loaded once per session."""

from __future__ import annotations

import functools

import pytest

from intercept import Scenario, preset_names


@functools.lru_cache(maxsize=None)
def preset(name: str) -> Scenario:
    """A preset, loaded once (its IK table is then shared by the tests)."""
    return Scenario.preset(name)


def fresh(name: str) -> Scenario:
    """A preset sharing the cached IK table but with an empty t_r cache (for counting/timing)."""
    return preset(name).replace()


@pytest.fixture(params=preset_names())
def preset_name(request) -> str:
    return request.param
