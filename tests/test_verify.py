"""``intercept.verify`` / ``intercept verify``: batches of scenarios checked against a dense scan
and the cold-started NLP, streamed to JSON Lines, resumable, the same records on one process,
two processes and a Dask LocalCluster."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from intercept import Scenario
from intercept.exceptions import InvalidInput
from intercept.verify import (
    VERDICTS,
    judge_record,
    parse_vary,
    read_records,
    variants,
    verify,
    verify_scenario,
)

BASE = Scenario.preset("front-center").to_dict()
VARY = {"speed": (0.2, 2.0), "start": "random"}


def _batch(n=12, seed=1):
    return list(variants(BASE, VARY, n, seed))


def _same(a: dict, b: dict, path="") -> None:
    """Records equal, floats to 1e-7 (the NLP converges to 1e-8 s; its last digits depend on the
    memory layout of the process that ran it), the measured times aside."""
    assert set(a) - {"timing"} == set(b) - {"timing"}, path
    for k in a:
        if k == "timing":
            continue
        x, y = a[k], b[k]
        if isinstance(x, dict):
            _same(x, y, f"{path}.{k}")
        elif isinstance(x, float) and isinstance(y, float):
            assert math.isclose(x, y, rel_tol=1e-7, abs_tol=1e-7), (path, k, x, y)
        else:
            assert x == y, (path, k, x, y)


def _by_index(records):
    return {r["index"]: r for r in records}


def test_parse_vary_forms_and_errors():
    v = parse_vary("speed=0.2:2.0, start=random,swivel=any|cw,detect=-0.8:-0.3,t_now=0:0.2,start=0.3")
    assert v["speed"] == (0.2, 2.0) and v["start"] == 0.3 and v["swivel"] == ("any", "cw")
    assert v["detect"] == (-0.8, -0.3) and v["t_now"] == (0.0, 0.2)
    assert parse_vary("") == {}
    for bad, msg in [("speed", "malformed"), ("colour=red", "unknown"), ("speed=2:1", "LO <= HI"),
                     ("speed=0:1", "> 0"), ("swivel=left", "left"), ("start=-1", "positive"),
                     ("speed=a:b", "range"), ("detect=nan:1", "finite")]:
        with pytest.raises(InvalidInput, match=msg):
            parse_vary(bad)


def test_variants_are_seeded_per_index():
    a = dict(variants(BASE, VARY, 10, 3))
    b = dict(variants(BASE, VARY, 5, 3))
    assert all(a[k] == b[k] for k in b)  # variant k does not depend on how many are drawn
    assert a[1] != a[2] and dict(variants(BASE, VARY, 5, 4))[1] != a[1]
    for d in a.values():
        sc = Scenario.from_dict(d)
        assert 0.2 <= sc.conveyor.speed <= 2.0 and sc.robot.within_limits(sc.q0)


def test_a_record_checks_the_planner_against_the_scan_and_the_nlp():
    k, d = _batch(1)[0]
    rec = verify_scenario(BASE, 0)
    assert rec["verdict"] == "agree" and rec["confirmed"]
    assert rec["planner"]["found"] and rec["dense"]["found"] and rec["nlp"]["found"]
    # the scan's first admissible point is no earlier than the planner's (up to tol), the NLP's T agrees
    assert rec["planner"]["catch_time"] <= rec["dense"]["catch_time"] + 1e-4
    assert abs(rec["planner"]["catch_time"] - rec["nlp"]["catch_time"]) < 1e-3
    assert rec["regret"] == pytest.approx(rec["planner"]["catch_time"] - rec["reference_time"])
    assert set(rec["timing"]) >= {"load_s", "planner_s", "dense_s", "nlp_s"}
    json.dumps(rec)


def test_a_scenario_that_raises_is_an_error_record_not_a_crash():
    bad = json.loads(json.dumps(BASE))
    bad["q0"] = [9.0] * 6  # outside the joint limits
    recs = []
    summary = verify([(0, bad), (1, BASE)], None)
    assert summary.counts["error"] == 1 and summary.counts["agree"] == 1
    rec = verify_scenario(bad, 0)
    assert rec["verdict"] == "error" and "limit" in rec["error"] and rec["regret"] is None
    del recs


def test_verdicts():
    found = lambda t: {"found": True, "catch_time": t}  # noqa: E731
    none = {"found": False, "catch_time": None}
    assert judge_record(found(1.0), found(1.0002), found(0.9999))["verdict"] == "agree"
    assert judge_record(found(1.01), found(1.02), found(1.0))["verdict"] == "planner late"
    assert judge_record(none, found(1.0), none)["verdict"] == "planner missed a catch"
    assert judge_record(found(1.0), found(1.0), none)["verdict"] == "NLP failed"
    r = judge_record(found(1.0), none, None)
    assert r["verdict"] == "agree" and not r["confirmed"]
    assert judge_record(none, none, none)["verdict"] == "agree"
    assert set(VERDICTS) == {"error", "planner missed a catch", "planner late", "NLP failed", "agree"}


def test_one_process_two_processes_and_dask_give_the_same_records(tmp_path):
    pytest.importorskip("dask.distributed")
    batch = _batch(12)
    one = verify(batch, tmp_path / "one.jsonl", workers=1)
    two = verify(batch, tmp_path / "two.jsonl", workers=2)
    dsk = verify(batch, tmp_path / "dask.jsonl", workers=2, dask="local")
    a, b, c = (_by_index(read_records(tmp_path / f)) for f in ("one.jsonl", "two.jsonl", "dask.jsonl"))
    assert sorted(a) == sorted(b) == sorted(c) == list(range(12))
    for k in a:
        _same(a[k], b[k])
        _same(a[k], c[k])
    assert one.counts == two.counts == dsk.counts


def test_resume_after_a_killed_run_gives_every_record_once(tmp_path):
    batch = _batch(10)
    full = tmp_path / "full.jsonl"
    verify(batch, full)
    lines = full.read_text().splitlines(keepends=True)
    cut = tmp_path / "cut.jsonl"
    cut.write_text("".join(lines[:4]) + lines[4][: len(lines[4]) // 2])  # killed while writing record 5
    summary = verify(batch, cut, resume=True)
    recs = read_records(cut)
    assert summary.skipped == 4 and summary.records == 10
    assert sorted(r["index"] for r in recs) == list(range(10))  # none twice, none lost
    a, b = _by_index(read_records(full)), _by_index(recs)
    for k in a:
        _same(a[k], b[k])
    again = verify(batch, cut, resume=True)  # nothing left to do
    assert again.skipped == 10 and len(read_records(cut)) == 10


def _cli(*args, **kw):
    exe = Path(sys.executable).with_name("intercept")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "intercept"]
    return cmd + list(args)


def test_cli_verify_prints_the_summary_and_streams_records(tmp_path):
    out = tmp_path / "o.jsonl"
    r = subprocess.run(_cli("verify", "--vary", "speed=0.2:2.0,start=random", "--count", "16", "--seed", "1",
                            "--workers", "2", "-o", str(out)), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "16 records" in r.stdout and "verdicts:" in r.stdout and "regret" in r.stdout
    assert len(read_records(out)) == 16
    assert r.stderr == ""  # no progress bar when stderr is not a terminal


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_cli_verify_killed_then_resumed_gives_every_record_once(tmp_path, sig):
    out = tmp_path / "o.jsonl"
    args = ("verify", "--vary", "speed=0.2:2.0,start=random", "--count", "150", "--seed", "2", "--workers", "2",
            "-o", str(out), "--quiet")
    p = subprocess.Popen(_cli(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and (not out.exists() or len(read_records(out)) < 20):
        time.sleep(0.2)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert p.returncode == 130 and err.strip().splitlines()[-1] == "intercept: interrupted"
    n_before = len(read_records(out))
    assert 20 <= n_before < 150
    r = subprocess.run(_cli(*args, "--resume"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    recs = read_records(out)
    assert sorted(x["index"] for x in recs) == list(range(150))
    assert f"({n_before} already done)" in r.stdout


def test_cli_verify_bad_input_is_one_line_exit_2(tmp_path):
    for args, msg in [(("verify", "--count", "0"), "--count"), (("verify", "--count", "3", "--vary", "speed=x"), "speed"),
                      (("verify", "--count", "3", "--workers", "0"), "--workers"),
                      (("verify", "--input", str(tmp_path / "nothing")), "no such file")]:
        r = subprocess.run(_cli(*args), capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stdout == "", (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr, (args, r.stderr)


def test_cli_verify_reads_a_folder_and_a_jsonl_file(tmp_path):
    folder = tmp_path / "sc"
    folder.mkdir()
    for k, d in _batch(3):
        (folder / f"{k}.json").write_text(json.dumps(d))
    r = subprocess.run(_cli("verify", "--input", str(folder)), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "3 records" in r.stdout, r.stderr
    lines = tmp_path / "s.jsonl"
    lines.write_text("\n".join(json.dumps(d) for _, d in _batch(2)) + "\n")
    r = subprocess.run(_cli("verify", "--input", str(lines)), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "2 records" in r.stdout, r.stderr


def test_report_and_parquet(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "o.jsonl"
    verify(_batch(6), out)
    from intercept.verify import save_report

    png = save_report(read_records(out), tmp_path / "report.png")
    assert png.stat().st_size > 10_000
    pa = pytest.importorskip("pyarrow.parquet")
    from intercept.verify import write_parquet

    t = pa.read_table(str(write_parquet(read_records(out), tmp_path / "o.parquet")))
    assert t.num_rows == 6 and "planner.catch_time" in t.column_names and "verdict" in t.column_names


def test_cli_parquet_without_pyarrow_is_a_clear_error(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pyarrow(name, *a, **k):
        if name.startswith("pyarrow"):
            raise ImportError("no pyarrow")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    from intercept.cli import main

    assert main(["verify", "--count", "2", "-o", str(tmp_path / "o.jsonl"), "--parquet", str(tmp_path / "o.parquet")]) == 2


def test_review_verdicts_and_records():
    found = lambda t, **k: {"found": True, "catch_time": t, **k}  # noqa: E731
    none = {"found": False, "catch_time": None}
    r = judge_record(found(1.0), none, none)  # only the planner catches: unconfirmed, not the NLP's fault
    assert r["verdict"] == "agree" and not r["confirmed"]
    assert judge_record(found(0.1, admissible=False), found(1.0), found(1.0))["verdict"] == "error"
    assert judge_record(none, found(1.0), none)["verdict"] == "planner missed a catch"


def test_read_records_skips_a_glued_line_and_counts_a_scenario_once(tmp_path):
    batch = _batch(3)
    out = tmp_path / "o.jsonl"
    verify(batch, out)
    lines = out.read_text().splitlines(keepends=True)
    # a killed run's cut line with the next run's first record glued on, then that run's others
    out.write_text(lines[0] + lines[1][:40] + lines[1] + lines[2] + lines[0])
    recs = read_records(out)
    assert sorted(r["index"] for r in recs) == [0, 2]  # the glued line is skipped, index 0 counted once
    summary = verify(batch, out, resume=True)
    assert summary.records == 3 and sorted(r["index"] for r in read_records(out)) == [0, 1, 2]
