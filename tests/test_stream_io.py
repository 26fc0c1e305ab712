"""The cell's scenario key (schema, round trip, bad values), objects with offset / yaw / id,
the stream's sources (seeded generators, JSON Lines and CSV files) and its records on disk."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from intercept import Scenario
from intercept.exceptions import ConfigurationOutOfLimits, InvalidInput, InvalidScenario, ScenarioFileError
from intercept.models.cell import Cell, object_conveyor
from intercept.models.conveyor import ConveyedObject
from intercept.stream import (ObjectFileError, periodic_arrivals, poisson_arrivals, read_objects, simulate,
                              write_objects)


# ------------------------------------------------------------------ the cell key
def test_cell_round_trips_through_to_dict_and_meets_the_schema():
    jsonschema = pytest.importorskip("jsonschema")
    sc = Scenario.preset("front-center")
    place = (sc.q0 + 0.2).tolist()
    c = sc.replace(cell=Cell(place=place, release_time=0.25))
    d = c.to_dict()
    assert d["cell"] == {"place": place, "release_time": 0.25}
    jsonschema.Draft202012Validator(Scenario.json_schema()).validate(d)
    back = Scenario.from_dict(json.loads(json.dumps(d)))
    assert back.cell == c.cell and np.array_equal(back.place, place) and back.cell.release_time == 0.25
    assert "cell" not in sc.to_dict() and np.array_equal(sc.place, sc.q0)  # no cell: the place is q0
    only = Scenario.from_dict({**sc.to_dict(), "cell": {"release_time": 0.1}})
    assert only.cell.place is None and np.array_equal(only.place, sc.q0)
    assert Scenario.from_dict(only.to_dict()).cell == only.cell


@pytest.mark.parametrize("cell, error, words", [
    ({"place": [0.0] * 6, "release": 0.1}, ScenarioFileError, "unknown key 'release'"),
    ({"release_time": -0.1}, InvalidScenario, "release_time"),
    ({"release_time": 61}, InvalidScenario, "release_time"),
    ({"release_time": "0.1"}, ScenarioFileError, "release_time"),
    ({"place": [0.0] * 5}, InvalidInput, "cell.place has 5 entries"),
    ({"place": [9.0, 0, 0, 0, 0, 0]}, ConfigurationOutOfLimits, ""),
    ({"place": "home"}, ScenarioFileError, "cell.place"),
])
def test_bad_cell_values_are_refused_naming_them(cell, error, words):
    d = {**Scenario.preset("front-center").to_dict(), "cell": cell}
    with pytest.raises(error) as exc:
        Scenario.from_dict(d)
    assert words in str(exc.value)


def test_the_schema_refuses_what_the_loader_refuses():
    jsonschema = pytest.importorskip("jsonschema")
    v = jsonschema.Draft202012Validator(Scenario.json_schema())
    base = Scenario.preset("front-center").to_dict()
    assert v.is_valid({**base, "cell": {"place": [0.0] * 6, "release_time": 0.2}})
    for bad in ({"release": 1}, {"release_time": -1}, {"place": "x"}, {"release_time": 100}):
        assert not v.is_valid({**base, "cell": bad})


# ------------------------------------------------------------------ objects and their grasp line
def test_an_offset_object_is_grasped_on_its_own_line():
    sc = Scenario.preset("front-center")
    conv = sc.conveyor
    assert object_conveyor(conv, 0.0, 0.0) is conv
    moved = object_conveyor(conv, 0.1, 0.3)
    d = conv.direction
    assert np.allclose(moved.origin - conv.origin, 0.1 * np.array([-d[1], d[0], 0.0]))
    assert moved.grasp_yaw == pytest.approx(conv.grasp_yaw + 0.3)
    assert (moved.speed, moved.s_min, moved.s_max) == (conv.speed, conv.s_min, conv.s_max)
    with pytest.raises(InvalidScenario, match="offset"):
        sc.replace(obj=ConveyedObject(-0.5, 0.0, offset=0.1))  # a scenario plans on its line only
    with pytest.raises(InvalidScenario, match="id"):
        ConveyedObject(0.0, 0.0, id=[1])
    o = ConveyedObject(0.0, 1.0, 0.05, -0.2, "a")
    assert o.to_dict() == {"s_detect": 0.0, "t_detect": 1.0, "offset": 0.05, "yaw": -0.2, "id": "a"}


def test_replace_with_equal_start_values_keeps_the_arrival_model():
    sc = Scenario.preset("front-center").replace()
    am = sc.arrival_model
    assert sc.replace(q0=list(sc.q0)).arrival_model is am
    assert sc.replace(q0=np.array(sc.q0), obj=ConveyedObject(-0.5, 0.2), grasp_hold=0.0).arrival_model is am
    other = sc.replace(q0=sc.q0 + 1e-3)
    assert other.arrival_model is not am and other._shared is not sc._shared
    moved = sc.replace(t_now=0.5)
    assert moved.arrival_model is not am and moved._shared is sc._shared  # the tables still shared


# ------------------------------------------------------------------ generators
def test_poisson_arrivals_are_seeded_at_the_rate_with_their_spreads():
    sc = Scenario.preset("front-center")
    a = poisson_arrivals(sc, rate=2.0, count=4000, seed=3, offset_spread=0.2, yaw_spread=1.0)
    assert a == poisson_arrivals(sc, rate=2.0, count=4000, seed=3, offset_spread=0.2, yaw_spread=1.0)
    assert a != poisson_arrivals(sc, rate=2.0, count=4000, seed=4, offset_spread=0.2, yaw_spread=1.0)
    t = np.array([o.t_detect for o in a])
    gaps = np.diff(np.concatenate([[sc.obj.t_detect], t]))
    assert np.all(gaps > 0) and np.mean(gaps) == pytest.approx(0.5, rel=0.05)
    assert np.std(gaps) == pytest.approx(0.5, rel=0.08)  # exponential: std = mean
    assert all(o.s_detect == sc.obj.s_detect for o in a) and [o.id for o in a[:3]] == [0, 1, 2]
    off = np.array([o.offset for o in a])
    yaw = np.array([o.yaw for o in a])
    assert off.min() >= -0.1 and off.max() <= 0.1 and off.std() == pytest.approx(0.2 / math.sqrt(12), rel=0.05)
    assert yaw.min() >= -0.5 and yaw.max() <= 0.5


def test_periodic_arrivals_keep_the_pitch():
    sc = Scenario.preset("front-center")
    a = periodic_arrivals(sc, pitch=0.4, count=10, seed=0)
    t = np.array([o.t_detect for o in a])
    assert np.allclose(np.diff(t), 0.4 / sc.conveyor.speed)
    j = periodic_arrivals(sc, pitch=0.4, count=200, seed=1, jitter=0.1)
    dt = np.array([o.t_detect for o in j]) - sc.obj.t_detect - 0.4 * np.arange(1, 201) / sc.conveyor.speed
    assert np.abs(dt).max() <= 0.05 / sc.conveyor.speed + 1e-12 and np.abs(dt).max() > 0.03 / sc.conveyor.speed


@pytest.mark.parametrize("call, words", [
    (lambda sc: poisson_arrivals(sc, rate=0, count=3), "rate"),
    (lambda sc: poisson_arrivals(sc, rate=1, count=-1), "count"),
    (lambda sc: poisson_arrivals(sc, rate=1, count=2.5), "count"),
    (lambda sc: poisson_arrivals(sc, rate=1, count=3, seed=-1), "seed"),
    (lambda sc: poisson_arrivals(sc, rate=1, count=3, offset_spread=-0.1), "offset_spread"),
    (lambda sc: periodic_arrivals(sc, pitch=float("nan"), count=3), "pitch"),
    (lambda sc: simulate(sc, [1.0]), "objects[0]"),
    (lambda sc: simulate(sc, [], policy="lifo"), "lifo"),
    (lambda sc: simulate(sc, [], horizon=0), "horizon"),
    (lambda sc: simulate(sc, [ConveyedObject(0, 0, id=1), ConveyedObject(0, 1, id=1)]), "id 1"),
])
def test_bad_stream_arguments_are_refused_naming_them(call, words):
    with pytest.raises(InvalidInput) as exc:
        call(Scenario.preset("front-center"))
    assert words in str(exc.value)


# ------------------------------------------------------------------ files
@pytest.mark.parametrize("ext", [".jsonl", ".csv"])
def test_objects_files_round_trip(tmp_path, ext):
    sc = Scenario.preset("front-center")
    objs = poisson_arrivals(sc, rate=1.0, count=20, seed=2, offset_spread=0.1, yaw_spread=0.2)
    path = write_objects(objs, tmp_path / f"objects{ext}")
    back = read_objects(path)
    assert [(o.s_detect, o.t_detect, o.offset, o.yaw) for o in back] == [(o.s_detect, o.t_detect, o.offset, o.yaw) for o in objs]
    assert [str(o.id) for o in back] == [str(o.id) for o in objs]


def test_a_minimal_csv_reads_with_defaults(tmp_path):
    p = tmp_path / "o.csv"
    p.write_text("s_detect,t_detect\n-0.6,0.0\n-0.6,0.5\n")
    objs = read_objects(p)
    assert [(o.offset, o.yaw, o.id) for o in objs] == [(0.0, 0.0, None), (0.0, 0.0, None)]


@pytest.mark.parametrize("name, text, words", [
    ("a.jsonl", '{"s_detect": 0, "t_detect": 0}\n{"s_detect": 0}\n', "line 2: missing field 't_detect'"),
    ("a.jsonl", '{"s_detect": 0, "t_detect": 0, "speed": 1}\n', "line 1: unknown field 'speed'"),
    ("a.jsonl", '[1, 2]\n', "line 1: expected a JSON object"),
    ("a.jsonl", '{"s_detect": "x", "t_detect": 0}\n', "line 1: field 's_detect'"),
    ("a.jsonl", '{"s_detect": 0, "t_detect": 0, "offset": true}\n', "line 1: field 'offset'"),
    ("a.jsonl", '{"s_detect": 1e30, "t_detect": 0}\n', "line 1: object s_detect"),
    ("a.csv", "id,s_detect,t_detect,width\n1,0,0,3\n", "line 1: unknown column 'width'"),
    ("a.csv", "id,s_detect,t_detect\n1,abc,0\n", "line 2: field 's_detect'"),
    ("a.csv", "id,s_detect,t_detect\n1,0,0,7\n", "line 2: more values than columns"),
])
def test_bad_objects_files_name_the_line(tmp_path, name, text, words):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ObjectFileError) as exc:
        read_objects(p)
    assert words in str(exc.value)


def test_records_write_as_json_lines(tmp_path):
    sc = Scenario.preset("front-center")
    run = simulate(sc, poisson_arrivals(sc, rate=1.0, count=6, seed=1), policy="spt")
    path = run.to_jsonl(tmp_path / "r.jsonl")
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(rows) == 6 and [r["id"] for r in rows] == [r["id"] for r in run.records]
    picked = [r for r in rows if r["status"] == "picked"]
    assert picked and set(picked[0]) >= {"id", "s_detect", "t_detect", "offset", "yaw", "status", "s", "catch_time", "q",
                                         "branch", "approach_start", "grasp_end", "carry_end", "release_end"}
    assert set(run.summary) >= {"policy", "objects", "picked", "lost", "picked_fraction", "picks_per_min", "utilisation",
                                "decision_time_ms"}
    assert set(run.summary["decision_time_ms"]) >= {"p50", "p99", "max"}
