"""The benchmark scripts run on a tiny size, so they cannot rot (no time is asserted)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_plan_runs(capsys):
    rows = _load("bench_plan").main(["--quick"])
    out = capsys.readouterr().out
    assert "FK unit" in out and len(rows) == 4
    for r in rows:
        assert r["unit"] > 0 and r["t_r"] > 0 and r["first"] > 0 and r["next"] > 0 and r["load"] > 0
        assert r["evals"] > 0  # the first plan builds the table


def test_bench_optim_runs(capsys):
    pytest.importorskip("casadi")
    _load("bench_optim").main(["--quick"])
    out = capsys.readouterr().out
    assert "median time [FK units]" in out and "success rate" in out


def test_bench_search_runs(capsys):
    pytest.importorskip("scipy")
    out = _load("bench_search").main(["--quick"])
    text = capsys.readouterr().out
    assert "next object" in text and "brentq" in text and "newton / brentq" in text
    rows = out["next object (table built)"]
    assert set(rows) == {"newton", "improved", "bisection"}
    for m, r in rows.items():
        assert all(x["total"] >= x["search"] >= 0 for x in r)


def test_sequencing_pairs_runs(capsys):
    mod = _load("sequencing_pairs")
    r = mod.main(["--count", "12", "--speed", "0.3"])
    assert 0 <= r["pattern"] <= r["pairs"] > 0
    b = mod.main(["--speed", "0.2", "--batches", "2", "--batch-size", "4"])
    assert b["batches"] == 2 and b["exact_picks"] >= b["greedy_picks"] >= 0
    out = capsys.readouterr().out
    assert "ordered pairs show the pattern" in out and "batches of 4 objects" in out
