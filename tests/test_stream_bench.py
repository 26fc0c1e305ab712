"""benchmarks/bench_stream.py runs on a tiny size, so it cannot rot (no time is asserted)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_stream.py"


def test_bench_stream_runs(capsys):
    spec = importlib.util.spec_from_file_location("bench_stream", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    results = mod.main(["--tiny"])
    out = capsys.readouterr().out
    assert "saturation rate mu" in out and "further-object plan()" in out and "gains" in out
    assert {r["robot"] for r in results} == {"ur5", "irb120"}
    for r in results:
        assert r["mu"] > 0 and r["object_cost_s"] > 0 and r["plan_further_s"] > 0
        row = r["rates"][1.5]
        assert set(row) == {"fifo", "spt", "cycle", "optimal"}
        assert all(0.0 < v["picked_fraction"] <= 1.0 for v in row.values())
