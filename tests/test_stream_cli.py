"""``intercept stream``: a real run in a subprocess, --compare, files out (records, trajectory,
plot), the sweep with resume; bad input exits 2 with one line on stderr."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile

import pytest

from intercept.stream import read_objects


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "intercept.cli", "stream", *args], capture_output=True, text=True,
                          cwd=cwd or tempfile.gettempdir(), timeout=180)


def test_stream_compare_writes_records_trajectory_and_plot(tmp_path):
    pytest.importorskip("matplotlib")
    rec, traj, png = tmp_path / "r.jsonl", tmp_path / "run.csv", tmp_path / "run.png"
    r = run("--rate", "1.5", "--count", "25", "--seed", "3", "--offset-spread", "0.2", "--compare", "--policy", "optimal",
            "-o", str(rec), "--trajectory", str(traj), "--plot", str(png), "--quiet")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("scenario front-center (ur5, belt 0.8 m/s, at-rest")
    rows = {ln.split()[0]: ln.split() for ln in lines if ln.split() and ln.split()[0] in ("fifo", "spt", "cycle", "optimal")}
    assert set(rows) == {"fifo", "spt", "cycle", "optimal"}
    assert all(int(v[1]) + int(v[2]) == 25 for v in rows.values())
    assert any("optimal:" in ln and "over fifo" in ln for ln in lines)
    records = [json.loads(x) for x in rec.read_text().splitlines()]
    assert len(records) == 25 and sum(x["status"] == "picked" for x in records) == int(rows["optimal"][1])
    with traj.open() as f:
        head = next(csv.reader(f))
    assert head[0] == "t [s]" and head[-2:] == ["phase", "object_id"]
    assert png.stat().st_size > 10_000


def test_stream_json_and_objects_file(tmp_path):
    objs = tmp_path / "o.csv"
    objs.write_text("id,s_detect,t_detect,offset,yaw\na,-0.6,0.0,0.05,0.1\nb,-0.6,0.3,-0.05,0\nc,-0.6,0.5,0,0\n")
    assert len(read_objects(objs)) == 3
    r = run("--objects", str(objs), "--policy", "spt", "--json", "--release", "0.1", "--catch", "velocity-matched",
            "--hold", "0.2")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["summary"]["policy"] == "spt" and d["summary"]["objects"] == 3 and d["summary"]["picked"] >= 1


def test_stream_sweep_resumes(tmp_path):
    out = tmp_path / "sweep.jsonl"
    args = ("--sweep", "--rates", "1,2", "--speeds", "0.6", "--seeds", "2", "--count", "12", "--policies", "fifo,cycle",
            "-o", str(out), "--quiet", "--json")
    r = run(*args)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["jobs"] == 4 and d["errors"] == 0 and len(d["table"]) == 4
    lines = out.read_text().splitlines()
    out.write_text("\n".join(lines[:2]) + "\n" + lines[2][:40])  # a run killed mid-record
    png = tmp_path / "sweep.png"
    r2 = run(*args, "--resume", "--report", str(png))
    assert r2.returncode == 0, r2.stderr
    assert png.stat().st_size > 10_000  # the report figure, from every record of the batch
    again = [json.loads(x) for x in out.read_text().splitlines()]
    assert sorted(x["index"] for x in again) == [0, 1, 2, 3]
    assert json.loads(r2.stdout)["table"] == d["table"]


@pytest.mark.parametrize("args, words", [
    ((), "no objects"),
    (("--rate", "1"), "--count"),
    (("--rate", "1", "--periodic", "0.5", "--count", "3"), "not both"),
    (("--rate", "-1", "--count", "3"), "rate"),
    (("--objects", "/no/such/file.jsonl"), "does not exist"),
    (("--rate", "1", "--count", "3", "--horizon", "0"), "horizon"),
    (("--rate", "1", "--count", "3", "--release", "-2"), "release_time"),
    (("--sweep", "--count", "3"), "--rates"),
    (("--sweep", "--rates", "1,x", "--count", "3"), "--rates"),
    (("--rate", "1", "--count", "3", "--policy", "lifo"), "invalid choice"),
])
def test_bad_input_exits_2_with_one_line(args, words, capsys):
    from intercept.cli import main

    try:
        code = main(["stream", *args])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("intercept: error:") and words in lines[0], err
    assert out == ""
