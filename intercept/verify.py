"""Checking one planner answer against another (the search against the NLP, and back).

:func:`disagreement` says whether two answers to the same scenario agree and, if not, why: the
cause a reviewer needs to decide which one to believe. ``intercept compare`` prints it beside
every NLP row.
"""

from __future__ import annotations

from .solution import Solution

__all__ = ["disagreement", "AGREE_TOL"]

AGREE_TOL = 1e-3  # [s]: catch times closer than this agree


def disagreement(reference: Solution, other: Solution, tol: float = AGREE_TOL, name: str | None = None) -> str:
    """Why ``other`` disagrees with ``reference`` (usually the search), or ``""`` if they agree.

    Two answers agree when neither finds a catch, or both do with catch times within ``tol``
    [s]; an answer of the trajectory NLP also agrees when it is later than the reference by less
    than 1 % of the motion (its piecewise-constant accelerations cannot reproduce the trapezoid).
    ``name`` labels ``other`` in the sentence (default: its method).
    """
    who = other.method if name is None else name
    if not reference.found and not other.found:
        return ""
    if reference.found and not other.found:
        return f"{who} found no catch ({other.message}); the reference catches at T = {reference.catch_time:.6g} s"
    if not reference.found:
        return (f"{who} catches at T = {other.catch_time:.6g} s, s = {other.s:.6g} m, where the reference found "
                f"none ({reference.message})")
    d = other.catch_time - reference.catch_time
    if abs(d) <= tol:
        return ""
    if d > 0 and other.details.get("formulation") == "trajectory":
        span = other.catch_time - float(other.details.get("t_now", 0.0))
        if d <= 0.01 * span:
            return ""
    if d < 0:
        return (f"{who} catches {-d:.3g} s earlier (T = {other.catch_time:.6g} s at s = {other.s:.6g} m, branch "
                f"{other.branch}): the reference missed it, or the two model different motions (a 7-joint arm's "
                "redundancy, a timing law the NLP does not model)")
    return (f"{who} catches {d:.3g} s later (T = {other.catch_time:.6g} s at s = {other.s:.6g} m, branch "
            f"{other.branch}): a later local optimum of the NLP, or a catch the reference has and the NLP's starts missed")


# =============================================================================== batches
#
# ``verify()`` runs the planner over many scenarios and checks each answer against two
# independent references: a dense scan of t_r over the window (every allowed IK branch and base
# direction, one vectorised call) and the endpoint NLP from a cold start (it never sees the
# planner's answer). Records stream to a JSON Lines file as they finish; ``resume=True`` skips
# the scenarios already recorded there.

import hashlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Iterable, Iterator  # noqa: E402

import numpy as np  # noqa: E402

from .exceptions import InterceptError, InvalidInput  # noqa: E402

__all__ += ["VERDICTS", "VARY_KEYS", "parse_vary", "variants", "verify_scenario", "judge_record", "verify", "progress_bar",
            "read_records", "VerifySummary", "DENSE_POINTS", "write_parquet", "save_report"]

#: Verdicts of a record, worst first.
VERDICTS = ("error", "planner missed a catch", "planner late", "NLP failed", "agree")
DENSE_POINTS = 2001  # belt points of the reference scan
#: ``--vary`` keys: what each varies, and the forms it takes.
VARY_KEYS = {
    "speed": "belt speed [m/s]: LO:HI (uniform)",
    "detect": "detection point s_detect [m]: LO:HI",
    "t_now": "start time [s]: LO:HI",
    "start": "start pose: 'random' (uniform within the joint limits, cut to +-pi) or R (q0 + uniform +-R rad)",
    "swivel": "turning rule: a|b|... of any, cw, ccw",
    "branch": "branch rule: a|b of any, start",
    "timing": "timing law: a|b of trapezoid, ruckig",
}
_CHOICES = {"swivel": ("any", "cw", "ccw"), "branch": ("any", "start"), "timing": ("trapezoid", "ruckig")}


def parse_vary(text: str) -> dict:
    """``"speed=0.2:2.0,start=random,swivel=any|cw"`` -> ``{"speed": (0.2, 2.0), "start": "random",
    "swivel": ("any", "cw")}``.

    Raises:
        InvalidInput: an unknown key, a malformed range or choice (named in the message).
    """
    out: dict = {}
    if text is None or not str(text).strip():
        return out
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        key, eq, value = part.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or key not in VARY_KEYS:
            raise InvalidInput(f"--vary: unknown or malformed item {part!r}; keys: {', '.join(VARY_KEYS)} (KEY=VALUE)")
        if key in _CHOICES:
            opts = tuple(v.strip() for v in value.split("|"))
            bad = [v for v in opts if v not in _CHOICES[key]]
            if bad or not opts:
                raise InvalidInput(f"--vary {key}: {bad[0] if bad else value!r} is not one of {', '.join(_CHOICES[key])}")
            out[key] = opts
        elif key == "start" and value == "random":
            out[key] = "random"
        elif key == "start":
            try:
                r = float(value)
            except ValueError:
                raise InvalidInput(f"--vary start={value!r}: give 'random' or a perturbation in rad") from None
            if not (r > 0 and math.isfinite(r)):
                raise InvalidInput(f"--vary start={value!r}: the perturbation must be a positive number of rad")
            out[key] = r
        else:
            lo, colon, hi = value.partition(":")
            try:
                a, b = float(lo), float(hi)
            except ValueError:
                raise InvalidInput(f"--vary {key}={value!r}: give a range LO:HI of numbers") from None
            if not colon or not (math.isfinite(a) and math.isfinite(b) and a <= b):
                raise InvalidInput(f"--vary {key}={value!r}: give a finite range LO:HI with LO <= HI")
            if key == "speed" and a <= 0:
                raise InvalidInput(f"--vary speed={value!r}: belt speeds must be > 0 m/s")
            out[key] = (a, b)
    return out


def variants(base: dict, vary: dict, count: int, seed: int) -> Iterator[tuple[int, dict]]:
    """``count`` variants of the scenario dict ``base`` (as :meth:`Scenario.to_dict` gives), each
    drawn from its own generator ``numpy.random.default_rng([seed, index])``: variant k is the
    same whatever else is drawn, so a batch resumes or splits without changing any record."""
    from .models.robot import Robot

    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InvalidInput(f"count = {count!r} must be a non-negative integer")
    robot = None
    for k in range(count):
        rng = np.random.default_rng([int(seed), k])
        d = json.loads(json.dumps(base))
        d["name"] = f"{base.get('name', 'scenario')}-v{k}"
        if "speed" in vary:
            d["conveyor"]["speed"] = float(rng.uniform(*vary["speed"]))
        if "detect" in vary:
            d["object"]["s_detect"] = float(rng.uniform(*vary["detect"]))
        if "t_now" in vary:
            d["t_now"] = float(rng.uniform(*vary["t_now"]))
        if "start" in vary:
            if robot is None:
                from .models.scenario import Scenario

                robot = Scenario.from_dict(base).robot if not isinstance(base.get("robot"), str) else Robot.preset(base["robot"])
            lo = np.maximum(robot.q_lower, -math.pi)
            hi = np.minimum(robot.q_upper, math.pi)
            if vary["start"] == "random":
                q0 = rng.uniform(lo, hi)
            else:
                q0 = np.clip(np.asarray(d["q0"], dtype=float) + rng.uniform(-vary["start"], vary["start"], len(d["q0"])),
                             robot.q_lower, robot.q_upper)
            d["q0"] = q0.tolist()
            d.pop("start_velocity", None)
        for key in ("swivel", "branch", "timing"):
            if key in vary:
                d[key] = str(rng.choice(vary[key]))
        yield k, d


def _hash(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def _dense(sc, points: int) -> dict:
    """The earliest admissible point of a dense scan of t_r (every allowed curve) over the window
    (with a grasp_hold, the first where some curve is admissible and its hold is checked clear at
    its samples)."""
    from .planner import search_window

    window, _ = search_window(sc)
    if window is None:
        return {"found": False, "s": None, "catch_time": None, "points": 0}
    xs = np.linspace(window[0], window[1], points)
    tr = sc.robot_arrival_times(xs)
    c1, c2 = sc.object_line
    ok = np.nonzero(tr <= c1 * xs + c2)[0]
    hold = float(getattr(sc, "grasp_hold", 0.0))
    if hold > 0.0 and ok.size:  # the first point where some curve is admissible and its hold clears every limit
        from .models.hold import hold_violation

        am = sc.arrival_model
        table, _ = am.table()
        keys = sorted(set(table.durations) | {p.key for p in table.pieces})
        for k, i in enumerate(ok.tolist()):
            x = float(xs[i])
            recs = sorted((r for r in (am.arrival_on(x, key) for key in keys) if r.reachable and r.time <= c1 * x + c2),
                          key=lambda r: r.time)
            jerk = sc.robot.j_max if sc.timing == "ruckig" else None
            if any(not hold_violation(sc.robot, sc.conveyor, r.q, x, hold, j_max=jerk) for r in recs):
                ok = ok[k:]
                break
        else:
            ok = ok[:0]
    if ok.size == 0:
        return {"found": False, "s": None, "catch_time": None, "points": points}
    i = int(ok[0])
    return {"found": True, "s": float(xs[i]), "catch_time": float(c1 * xs[i] + c2), "points": points,
            "spacing": float(xs[1] - xs[0])}


def verify_scenario(d: dict, index: int = 0, *, dense_points: int = DENSE_POINTS, solver: str | None = None,
                    tol: float = AGREE_TOL) -> dict:
    """One record: the planner's answer (default method), the cold-started endpoint NLP's, a dense
    scan's earliest admissible point, and the verdict (:data:`VERDICTS`). Never raises on a bad
    scenario or a failing solver: the record carries the error (``verdict="error"``).

    ``regret`` [s] is the planner's catch time minus the earliest of the references' (a catch the
    dense scan misses between its points, or the NLP misses from its starts, does not count
    against the planner). Times measured are under ``"timing"`` (they differ between runs; every
    other field is deterministic)."""
    from .models.scenario import Scenario
    from .optim import available_solvers
    from .planner import plan

    rec: dict[str, Any] = {"index": int(index), "name": d.get("name"), "hash": _hash(d), "scenario": d}
    timing: dict[str, float] = {}
    try:
        t0 = time.perf_counter()
        sc = Scenario.from_dict(d)
        timing["load_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = plan(sc)
        timing["planner_s"] = time.perf_counter() - t0
        rec["planner"] = {"found": sol.found, "mode": sol.mode.value if sol.found else None, "s": sol.s,
                          "catch_time": sol.catch_time, "method": sol.method, "evaluations": sol.evaluations,
                          "message": "" if sol.found else sol.message}
        if sol.found:  # its own point admissible, by a fresh scenario's t_r (not the plan's records)
            fresh = sc.replace()
            rec["planner"]["admissible"] = bool(fresh.robot_arrival_time(sol.s) <= fresh.object_arrival_time(sol.s) + 1e-4)
        t0 = time.perf_counter()
        rec["dense"] = _dense(sc.replace(), dense_points)
        timing["dense_s"] = time.perf_counter() - t0
        nlp = None
        if sc.timing == "trapezoid" and (sc.v0 is None or not np.any(sc.v0)):
            chosen = solver or ("fatrop" if "fatrop" in available_solvers() else "ipopt")
            t0 = time.perf_counter()
            res = plan(sc.replace(), method="casadi", solver=chosen, warm_start="cold")
            timing["nlp_s"] = time.perf_counter() - t0
            nlp = {"solver": chosen, "found": res.found, "status": res.details.get("nlp_status"),
                   "s": res.s, "catch_time": res.catch_time, "message": "" if res.found else res.message}
        rec["nlp"] = nlp
    except KeyboardInterrupt:
        raise
    except InterceptError as exc:
        rec.update(verdict="error", error=f"{type(exc).__name__}: {exc}", regret=None, timing=timing)
        return rec
    except Exception as exc:  # noqa: BLE001 - a batch must survive any one scenario
        rec.update(verdict="error", error=f"{type(exc).__name__}: {exc}", regret=None, timing=timing)
        return rec
    rec.update(judge_record(rec["planner"], rec["dense"], rec["nlp"], tol))
    rec["timing"] = timing
    return rec


def judge_record(planner: dict, dense: dict, nlp: dict | None, tol: float = AGREE_TOL) -> dict:
    """The verdict of one record from its three answers (each ``{"found", "catch_time", ...}``;
    ``nlp`` None where the NLP does not apply, e.g. a jerk-limited timing law):

    * "planner missed a catch": a reference catches, the planner does not;
    * "planner late": the planner's catch is later than the earliest reference by more than ``tol``;
    * "NLP failed": the scan catches but the NLP found nothing;
    * "error": the planner's catch is not admissible at its own point (``planner["admissible"]``
      False: t_r > t_o + tol there, checked by a fresh t_r evaluation);
    * "agree": otherwise (``confirmed`` False where only the planner catches: a window narrower
      than the scan's spacing that the NLP's starts missed too).
    """
    refs = [x["catch_time"] for x in (dense, nlp) if x is not None and x["found"]]
    ref = min(refs) if refs else None
    regret = (planner["catch_time"] - ref) if (planner["found"] and ref is not None) else None
    if planner.get("admissible") is False:
        verdict = "error"  # the planner's catch is not a catch: t_r > t_o at its point
    elif ref is not None and not planner["found"]:
        verdict = "planner missed a catch"
    elif regret is not None and regret > tol:
        verdict = "planner late"
    elif nlp is not None and not nlp["found"] and dense["found"]:
        verdict = "NLP failed"
    else:
        verdict = "agree"
    confirmed = bool(planner["found"] and ref is not None) or (not planner["found"] and ref is None)
    return {"reference_time": ref, "regret": regret, "verdict": verdict, "confirmed": confirmed}


def _verify_chunk(items: list, dense_points: int, solver: str | None) -> list:
    return [verify_scenario(d, k, dense_points=dense_points, solver=solver) for k, d in items]


def _init_worker() -> None:  # pragma: no cover - runs in the worker processes
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if sys.platform.startswith("linux"):  # die with the parent, also when it is killed (SIGKILL)
        try:
            import ctypes

            ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def read_records(path: str | Path, *, repair: bool = False) -> list[dict]:
    """The complete records of a JSON Lines file (a line cut short by a killed run is dropped;
    with ``repair`` the file is truncated after the last complete record)."""
    path = Path(path)
    if not path.exists():
        return []
    out, good_end = [], 0
    with path.open("rb") as f:
        data = f.read()
    pos = 0
    for line in data.splitlines(keepends=True):
        end = pos + len(line)
        pos = end
        try:
            rec = json.loads(line)
        except ValueError:  # a line cut short (a killed run), perhaps with a later run's record glued on
            rec = None
        if line.endswith(b"\n") and isinstance(rec, dict) and "index" in rec and "hash" in rec:
            out.append(rec)
            good_end = end
    if repair and good_end < len(data):
        with path.open("r+b") as f:
            f.truncate(good_end)
    seen, unique = set(), []
    for rec in out:  # the same scenario twice (two plain runs into one file): the first counts
        key = (rec["index"], rec["hash"])
        if key not in seen:
            seen.add(key)
            unique.append(rec)
    return unique


@dataclass
class VerifySummary:
    """What :func:`verify` found: counts per verdict, the planner's regret, evaluations and times."""

    records: int
    counts: dict
    regret: dict  # median / p99 / max [s] over records with both a planner catch and a reference
    evaluations: dict  # mean / max t_r evaluations of the planner
    times: dict  # median [s] per part (load, planner, dense, nlp)
    skipped: int = 0  # already in the output file (resume)
    wall_s: float = 0.0
    worst: list = field(default_factory=list)  # (regret, index, name) of the latest catches

    def text(self) -> str:
        lines = [f"{self.records} records ({self.skipped} already done) in {self.wall_s:.1f} s"]
        lines.append("verdicts: " + ", ".join(f"{k} {self.counts.get(k, 0)}" for k in VERDICTS))
        if self.regret:
            r = self.regret
            lines.append(f"regret (planner - reference) over {r['n']} catches: median {r['median']:.3g} s, "
                         f"p99 {r['p99']:.3g} s, max {r['max']:.3g} s")
        if self.evaluations:
            lines.append(f"planner t_r evaluations: mean {self.evaluations['mean']:.2f}, max {self.evaluations['max']}")
        if self.times:
            lines.append("median time per scenario: " + ", ".join(f"{k} {1e3 * v:.2f} ms" for k, v in self.times.items()))
        for reg, k, name in self.worst[:3]:
            lines.append(f"  latest planner catch: {name} (index {k}): {reg:+.3g} s")
        return "\n".join(lines)


def _summarise(records: list[dict], skipped: int, wall: float) -> VerifySummary:
    counts = {k: 0 for k in VERDICTS}
    for r in records:
        counts[r.get("verdict", "error")] = counts.get(r.get("verdict", "error"), 0) + 1
    regs = np.array([r["regret"] for r in records if r.get("regret") is not None], dtype=float)
    regret = {}
    if regs.size:
        regret = {"n": int(regs.size), "median": float(np.median(regs)), "p99": float(np.percentile(regs, 99)),
                  "max": float(regs.max())}
    ev = [r["planner"]["evaluations"] for r in records if r.get("planner")]
    evaluations = {"mean": float(np.mean(ev)), "max": int(max(ev))} if ev else {}
    times = {}
    for key in ("load_s", "planner_s", "dense_s", "nlp_s"):
        v = [r["timing"][key] for r in records if key in r.get("timing", {})]
        if v:
            times[key[:-2]] = float(np.median(v))
    worst = sorted(((r["regret"], r["index"], r["name"]) for r in records if r.get("regret") is not None), reverse=True)
    return VerifySummary(len(records), counts, regret, evaluations, times, skipped, wall, worst[:5])


def progress_bar(total: int, enabled: bool, unit: str, *, leave: bool = True):
    """A tqdm progress line on stderr (rate and ETA), or a disabled one that draws nothing."""
    from tqdm import tqdm  # the text bar (tqdm.auto would want ipywidgets in a notebook)

    return tqdm(total=total, disable=not (enabled and total > 0), file=sys.stderr, unit=unit, leave=leave,
                dynamic_ncols=True, mininterval=0.1)


def _check_output(out: str | Path, wanted: set, resume: bool, overwrite: bool) -> None:
    """Refuse to mix two batches in one records file: an existing file is written to only with
    ``resume`` (and only if every record in it belongs to this batch: an (index, hash) pair of
    it) or ``overwrite`` (emptied first)."""
    path = Path(out)
    if resume and overwrite:
        raise InvalidInput("resume and overwrite exclude each other: resume keeps the records of the file, overwrite drops them")
    try:
        size = path.stat().st_size if path.exists() else 0
    except OSError as exc:
        raise InvalidInput(f"cannot read the records file {str(path)!r}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise InvalidInput(f"the records file {str(path)!r} is a directory")
    if size == 0:
        return
    if overwrite:
        path.write_bytes(b"")
        return
    if not resume:
        n = len(read_records(path))
        raise InvalidInput(f"the records file {str(path)!r} exists ({n} records): resume its batch (--resume), "
                           "replace it (--overwrite) or give another file")
    for rec in read_records(path):
        if (rec["index"], rec["hash"]) not in wanted:
            raise InvalidInput(
                f"the records file {str(path)!r} holds a record of another batch (index {rec['index']}, "
                f"{str(rec.get('name'))[:60]!r}: not this batch's scenario {rec['index']}): resume only the batch that "
                "wrote it, replace it (--overwrite) or give another file")


def verify(scenarios: Iterable, out: str | Path | None = None, *, workers: int = 1, dask: str | None = None,
           resume: bool = False, progress: bool | None = None, dense_points: int = DENSE_POINTS,
           solver: str | None = None, chunk: int = 4, overwrite: bool = False) -> VerifySummary:
    """Verify the planner on many scenarios (see :func:`verify_scenario` for one record).

    Args:
        scenarios: ``(index, scenario dict)`` pairs (as :func:`variants` gives) or scenario dicts
            (indexed in order).
        out: a JSON Lines file the records are written to as they finish (None: kept in memory).
            An existing file is refused unless ``resume`` or ``overwrite``.
        workers: local worker processes (1: this process).
        dask: a ``dask.distributed`` scheduler address, or ``"local"`` for a LocalCluster of
            ``workers`` processes (needs the ``dask`` extra); the records are the same.
        resume: skip the scenarios whose (index, hash) is already in ``out`` (a record cut short
            by a killed run is dropped and recomputed); refused if ``out`` holds a record that is
            not one of this batch's scenarios (another batch's).
        overwrite: empty an existing ``out`` first.
        progress: a progress bar on stderr (tqdm; default: when stderr is a terminal).

    Returns:
        A :class:`VerifySummary` over every record of this batch (earlier ones included on resume).

    Raises:
        InvalidInput: bad workers or dask address; an existing ``out`` without ``resume`` or
            ``overwrite``, or with another batch's records; MissingDependency without dask installed.
        KeyboardInterrupt: Ctrl-C; the records finished so far are in ``out``.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInput(f"workers = {workers!r} must be a positive integer")
    items: list = []
    for k, it in enumerate(scenarios):
        if isinstance(it, dict):
            items.append((k, it))
        else:
            idx, d = it
            items.append((int(idx), d))
    done_records: list[dict] = []
    wanted = {(k, _hash(d)) for k, d in items}
    if out is not None:
        _check_output(out, wanted, bool(resume), bool(overwrite))
    if out is not None and resume:
        done_records = read_records(out, repair=True)
    done = {(r["index"], r["hash"]) for r in done_records}
    todo = [(k, d) for k, d in items if (k, _hash(d)) not in done]
    kept = [r for r in done_records if (r["index"], r["hash"]) in wanted]
    skipped = len(items) - len(todo)
    bar = progress_bar(len(todo), sys.stderr.isatty() if progress is None else bool(progress), "scenario")
    records: list[dict] = []
    t0 = time.perf_counter()
    fh = None
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        fh = open(out, "a", encoding="utf-8")

    def emit(batch: list) -> None:
        for rec in batch:
            records.append(rec)
            if fh is not None:
                fh.write(json.dumps(rec, separators=(",", ":")) + "\n")
        if fh is not None:
            fh.flush()
        bar.update(len(batch))

    chunks = [todo[i:i + chunk] for i in range(0, len(todo), chunk)]
    try:
        if dask is not None:
            _run_dask(chunks, dask, workers, dense_points, solver, emit)
        elif workers == 1:
            for c in chunks:
                emit(_verify_chunk(c, dense_points, solver))
        else:
            from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

            with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as ex:
                pending = {ex.submit(_verify_chunk, c, dense_points, solver) for c in chunks}
                try:
                    while pending:
                        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for f in finished:
                            emit(f.result())
                except BaseException:
                    for f in pending:
                        f.cancel()
                    raise
    finally:
        bar.close()
        if fh is not None:
            fh.close()
    return _summarise(kept + records, skipped, time.perf_counter() - t0)


def _run_dask(chunks, address, workers, dense_points, solver, emit) -> None:
    from .exceptions import MissingDependency

    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise MissingDependency("dask.distributed is not installed: pip install 'conveyor-intercept[dask]'") from exc
    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        if not isinstance(address, str) or not address.strip():
            raise InvalidInput(f"dask = {address!r}: give a scheduler address (tcp://host:8786) or 'local'")
        client = Client(address)
    try:
        futures = client.map(_verify_chunk, chunks, dense_points=dense_points, solver=solver, pure=False)
        for fut in as_completed(futures):
            emit(fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _flat(rec: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in rec.items():
        key = f"{prefix}{k}"
        if k == "scenario":
            out[key] = json.dumps(v, sort_keys=True)
        elif isinstance(v, dict):
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def write_parquet(records: list[dict], path: str | Path) -> Path:
    """The records as one Parquet table (nested fields flattened to dotted columns, the scenario
    as its JSON text). Needs pyarrow.

    Raises:
        MissingDependency: pyarrow is not installed.
    """
    from .exceptions import MissingDependency

    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise MissingDependency("writing Parquet needs pyarrow: pip install pyarrow (the JSON Lines file has every record)") from exc
    rows = [_flat(r) for r in records]
    cols = sorted({k for r in rows for k in r})
    table = pa.table({c: [r.get(c) for r in rows] for c in cols})
    pq.write_table(table, str(path))
    return Path(path)


def save_report(records: list[dict], path: str | Path, worst: int = 3) -> Path:
    """A figure: the histogram of the planner's regret (catch time minus the references'), the
    verdict counts, and the arrival curves of the ``worst`` latest planner catches. Needs
    matplotlib (the ``plot`` extra)."""
    from .plotting import _pyplot, plot_arrival_curves

    plt = _pyplot()
    from .models.scenario import Scenario
    from .planner import plan

    regs = np.array([r["regret"] for r in records if r.get("regret") is not None], dtype=float)
    bad = sorted((r for r in records if r.get("regret") is not None), key=lambda r: -r["regret"])[:worst]
    ncol = 2 + len(bad)
    fig, axes = plt.subplots(1, ncol, figsize=(6 * ncol, 4.6), squeeze=False)
    ax = axes[0][0]
    if regs.size:
        ax.hist(np.clip(regs, -1e-3, None) * 1e3, bins=40, color="tab:blue")
    ax.set_xlabel("planner catch time - reference [ms]")
    ax.set_ylabel("scenarios")
    ax.set_title(f"regret over {regs.size} catches")
    ax = axes[0][1]
    counts = [sum(r.get("verdict") == v for r in records) for v in VERDICTS]
    ax.barh(list(VERDICTS), counts, color=["tab:red", "tab:red", "tab:orange", "tab:olive", "tab:green"])
    for y, c in enumerate(counts):
        ax.text(c, y, f" {c}", va="center")
    ax.set_title(f"verdicts of {len(records)} records")
    for ax, r in zip(axes[0][2:], bad):
        sc = Scenario.from_dict(r["scenario"])
        plot_arrival_curves(sc, plan(sc), ax=ax, samples=300)
        ax.set_title(f"{r['name']}: regret {1e3 * r['regret']:+.3f} ms", fontsize=10)
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)
    return Path(path)
