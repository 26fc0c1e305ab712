"""Where a stream's objects come from: a file (JSON Lines or CSV) or a seeded generator.

Every object is a :class:`~intercept.models.conveyor.ConveyedObject` with an ``id``, its
detection ``(s_detect, t_detect)`` and its lateral ``offset`` [m] (to the left of the belt line,
seen from above facing the belt direction) and grasp ``yaw`` [rad]. The generators detect each
object at the scenario's detection point ``scenario.obj.s_detect``, the process starting at its
``t_detect``; offsets and yaws are uniform in ``[-spread/2, spread/2]``. Each generator draws
from ``numpy.random.default_rng(seed)``: the same seed gives the same objects.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from intercept.exceptions import InterceptError, InvalidInput
from intercept.models._checks import path_arg, regular_file, show_value
from intercept.models.conveyor import ConveyedObject

__all__ = ["ObjectFileError", "poisson_arrivals", "periodic_arrivals", "read_objects", "write_objects",
           "OBJECT_FIELDS", "MAX_OBJECTS"]

#: Columns of an objects file (``id`` and the last two optional).
OBJECT_FIELDS = ("id", "s_detect", "t_detect", "offset", "yaw")
#: Most objects in one stream (file or generator).
MAX_OBJECTS = 1_000_000
MAX_FILE_BYTES = 200_000_000


class ObjectFileError(InvalidInput):
    """An objects file that cannot be read or breaks its format (the message names the line)."""


def _count(count) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 0 <= count <= MAX_OBJECTS:
        raise InvalidInput(f"count = {show_value(count)} must be an integer from 0 to {MAX_OBJECTS}")
    return int(count)


def _seed(seed):
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInput(f"seed = {show_value(seed)} must be a non-negative integer (or None)")
    return int(seed)


def _positive(value, what: str, unit: str) -> float:
    if isinstance(value, (bool, str, bytes)) or value is None:
        raise InvalidInput(f"{what} must be a number in {unit}, got {show_value(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInput(f"{what} must be a number in {unit}, got {show_value(value)}") from None
    if not (v > 0 and math.isfinite(v)):
        raise InvalidInput(f"{what} = {show_value(value)} {unit} must be positive and finite")
    return v


def _spread(value, what: str, unit: str) -> float:
    v = 0.0 if value in (None, 0) else _positive(value, what, unit)
    return v


def _objects(scenario, times: np.ndarray, rng, offset_spread: float, yaw_spread: float) -> list:
    s_d = scenario.obj.s_detect
    n = len(times)
    offsets = rng.uniform(-0.5, 0.5, n) * offset_spread if offset_spread else np.zeros(n)
    yaws = rng.uniform(-0.5, 0.5, n) * yaw_spread if yaw_spread else np.zeros(n)
    return [ConveyedObject(s_d, float(t), float(w), float(y), i) for i, (t, w, y) in
            enumerate(zip(times.tolist(), offsets.tolist(), yaws.tolist()))]


def poisson_arrivals(scenario, rate: float, count: int, seed: int | None = 0, offset_spread: float = 0.0,
                     yaw_spread: float = 0.0) -> list:
    """``count`` objects detected at the scenario's detection point as a Poisson process of
    ``rate`` [objects/s] from the scenario object's ``t_detect`` (exponential gaps), with ids
    0, 1, ..., offsets uniform in ``+-offset_spread/2`` [m] and yaws in ``+-yaw_spread/2`` [rad].

    Raises:
        InvalidInput: a rate, count, seed or spread that is not a number of the right kind.
    """
    rate = _positive(rate, "rate", "objects/s")
    count, seed = _count(count), _seed(seed)
    w, y = _spread(offset_spread, "offset_spread", "m"), _spread(yaw_spread, "yaw_spread", "rad")
    rng = np.random.default_rng(seed)
    times = scenario.obj.t_detect + np.cumsum(rng.exponential(1.0 / rate, count))
    return _objects(scenario, times, rng, w, y)


def periodic_arrivals(scenario, pitch: float, count: int, seed: int | None = 0, jitter: float = 0.0,
                      offset_spread: float = 0.0, yaw_spread: float = 0.0) -> list:
    """``count`` objects ``pitch`` [m] apart on the belt (one every ``pitch / speed`` seconds
    from the scenario object's ``t_detect``), each displaced along the belt uniformly within
    ``+-jitter/2`` [m] (as a detection time shift; the order may change where the jitter exceeds
    the pitch), offsets and yaws as for :func:`poisson_arrivals`.

    Raises:
        InvalidInput: a pitch, jitter, count, seed or spread that is not a number of the right kind.
    """
    pitch = _positive(pitch, "pitch", "m")
    jitter = _spread(jitter, "jitter", "m")
    count, seed = _count(count), _seed(seed)
    w, y = _spread(offset_spread, "offset_spread", "m"), _spread(yaw_spread, "yaw_spread", "rad")
    rng = np.random.default_rng(seed)
    v = scenario.conveyor.speed
    times = scenario.obj.t_detect + (pitch * np.arange(1, count + 1) + rng.uniform(-0.5, 0.5, count) * jitter) / v
    objs = _objects(scenario, times, rng, w, y)
    return sorted(objs, key=lambda o: o.t_detect)


# ---------------------------------------------------------------------------------- files
def _object(row: dict, where: str) -> ConveyedObject:
    unknown = [k for k in row if k not in OBJECT_FIELDS]
    if unknown:
        raise ObjectFileError(f"{where}: unknown field {show_value(unknown[0])}; fields: {', '.join(OBJECT_FIELDS)}")
    for k in ("s_detect", "t_detect"):
        if k not in row:
            raise ObjectFileError(f"{where}: missing field {k!r}")
    vals = {}
    for k in ("s_detect", "t_detect", "offset", "yaw"):
        if k not in row or row[k] in (None, ""):
            if k in ("s_detect", "t_detect"):
                raise ObjectFileError(f"{where}: field {k!r} is empty")
            continue
        v = row[k]
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                raise ObjectFileError(f"{where}: field {k!r} = {show_value(row[k])} is not a number") from None
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ObjectFileError(f"{where}: field {k!r} = {show_value(v)} is not a number")
        vals[k] = v
    oid = row.get("id")
    if isinstance(oid, str) and oid.strip() == "":
        oid = None
    try:
        return ConveyedObject(vals["s_detect"], vals["t_detect"], vals.get("offset", 0.0), vals.get("yaw", 0.0), oid)
    except InterceptError as exc:
        raise ObjectFileError(f"{where}: {exc}") from None


def read_objects(path) -> list:
    """The objects of a JSON Lines file (one object per line: ``{"id": ..., "s_detect": ...,
    "t_detect": ..., "offset": ..., "yaw": ...}``; blank lines skipped) or a CSV file (``.csv``:
    a header naming the columns ``id, s_detect, t_detect, offset, yaw``; ``id``, ``offset`` and
    ``yaw`` optional), in the file's order. CSV ids are kept as text.

    Raises:
        InvalidInput: not a path; ObjectFileError: the file cannot be read, is not UTF-8, or a
            line breaks the format (named with its line number).
    """
    path = path_arg(path, "objects")
    regular_file(path, "objects", MAX_FILE_BYTES, ObjectFileError)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise ObjectFileError(f"cannot read objects file {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ObjectFileError(f"objects file {str(path)!r} is not UTF-8 text") from None
    out = []
    if path.suffix.lower() == ".csv":
        reader = csv.DictReader(io.StringIO(text))
        if reader.fieldnames is None:
            return []
        names = [f.strip() for f in reader.fieldnames]
        bad = [f for f in names if f not in OBJECT_FIELDS]
        if bad:
            raise ObjectFileError(f"{path.name} line 1: unknown column {bad[0]!r}; columns: {', '.join(OBJECT_FIELDS)}")
        for n, row in enumerate(reader, start=2):
            if None in row:
                raise ObjectFileError(f"{path.name} line {n}: more values than columns")
            out.append(_object({k.strip(): (v.strip() if isinstance(v, str) else v) for k, v in row.items()},
                               f"{path.name} line {n}"))
            if len(out) > MAX_OBJECTS:
                raise ObjectFileError(f"{path.name}: more than {MAX_OBJECTS} objects")
        return out
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except ValueError as exc:
            raise ObjectFileError(f"{path.name} line {n}: not JSON ({exc})") from None
        if not isinstance(row, dict):
            raise ObjectFileError(f"{path.name} line {n}: expected a JSON object, got {type(row).__name__}")
        out.append(_object(row, f"{path.name} line {n}"))
        if len(out) > MAX_OBJECTS:
            raise ObjectFileError(f"{path.name}: more than {MAX_OBJECTS} objects")
    return out


def write_objects(objects, path) -> Path:
    """Write objects to a JSON Lines file (or CSV for a ``.csv`` name) that :func:`read_objects`
    reads back."""
    path = Path(path_arg(path, "objects"))
    rows = [{"id": o.id, "s_detect": o.s_detect, "t_detect": o.t_detect, "offset": o.offset, "yaw": o.yaw} for o in objects]
    with path.open("w", encoding="utf-8", newline="") as f:
        if path.suffix.lower() == ".csv":
            w = csv.DictWriter(f, fieldnames=list(OBJECT_FIELDS))
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if v is None else repr(v) if isinstance(v, float) else v) for k, v in r.items()})
        else:
            for r in rows:
                f.write(json.dumps(r) + "\n")
    return path
