"""The shipped JSON Schema of scenario files: valid itself, met by every preset, example and test
scenario file, and in agreement with the loader's strict checks on fuzzed scenario dicts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intercept import InterceptError, Scenario
from intercept.exceptions import ScenarioFileError

jsonschema = pytest.importorskip("jsonschema")
ROOT = Path(__file__).resolve().parent.parent
SCHEMA = Scenario.json_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
FILES = sorted(
    [p for p in (ROOT / "models" / "scenarios").glob("*.json") if p.name != "index.json"]
    + list((ROOT / "examples").glob("*.json"))
    + [p for p in (ROOT / "tests" / "data" / "repro").glob("*.json") if p.name != "expected.json"]  # the answers
    + list((ROOT / "tests" / "data" / "review").glob("*.json"))
    + list((ROOT / "tests" / "data" / "repro" / "user-robots" / "scenarios").glob("*.json"))
)


def test_the_schema_is_a_valid_draft_2020_12_schema_shipped_in_the_package():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    from importlib import resources

    assert resources.files("intercept").joinpath("schema/scenario.schema.json").is_file()


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_shipped_and_test_scenario_file_meets_the_schema(path):
    errors = list(VALIDATOR.iter_errors(json.loads(path.read_text())))
    assert not errors, errors[0].message


def test_to_dict_output_meets_the_schema():
    for name in ("front-center", "rear-center-any-branch", "too-fast"):
        assert VALIDATOR.is_valid(Scenario.preset(name).to_dict())


BASE = json.loads((ROOT / "models" / "scenarios" / "front-center.json").read_text())
PATHS = [("name",), ("description",), ("robot",), ("q0",), ("t_now",), ("conveyor",), ("conveyor", "origin"),
         ("conveyor", "direction"), ("conveyor", "speed"), ("conveyor", "window"), ("conveyor", "grasp_height"),
         ("conveyor", "grasp_yaw"), ("object",), ("object", "s_detect"), ("object", "t_detect"), ("swivel",),
         ("branch",), ("timing",)]
JUNK = st.one_of(st.none(), st.booleans(), st.text(max_size=4), st.integers(-3, 3), st.floats(-2, 2),
                 st.lists(st.floats(-1, 1), max_size=4), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(path=st.sampled_from(PATHS), how=st.sampled_from(["delete", "junk", "unknown-key"]), junk=JUNK)
def test_the_loader_agrees_with_the_schema_on_fuzzed_dicts(path, how, junk):
    d = json.loads(json.dumps(BASE))
    parent = d
    for k in path[:-1]:
        parent = parent[k]
    if how == "delete":
        parent.pop(path[-1], None)
    elif how == "junk":
        parent[path[-1]] = junk
    else:
        target = parent[path[-1]] if isinstance(parent.get(path[-1]), dict) else parent
        target["zz_unknown"] = 1
    schema_ok = VALIDATOR.is_valid(d)
    try:
        Scenario.from_dict(d)
        loaded, structural = True, False
    except ScenarioFileError:
        loaded, structural = False, True
    except InterceptError:  # a value the loader checks beyond the schema (limits, lengths, reach)
        loaded, structural = False, False
    if not schema_ok:
        assert not loaded, f"the loader took a dict the schema refuses: {path} {how} {junk!r}"
    if structural and how in ("delete", "unknown-key"):
        assert not schema_ok, f"the schema takes a dict the loader refuses as malformed: {path} {how}"
