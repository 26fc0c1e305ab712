"""A study at scale: arrival rates x belt speeds x policies x seeds, on the worker pool (or Dask)
of ``intercept verify``, with resumable JSON Lines records and a report figure.

Each *job* is one (belt speed, rate, seed): its Poisson arrivals are drawn once and every policy
runs on them, sharing the pick models (each object class is built once per job). A record per
job: its inputs, the hash of them, and per policy the run's summary. Records stream to the
output file as jobs finish; ``resume=True`` skips the jobs already there (a line cut short by a
kill is dropped and recomputed), as :func:`intercept.verify.verify` does.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from intercept.exceptions import InvalidInput

__all__ = ["sweep_jobs", "run_job", "sweep", "table", "save_sweep_report"]


def sweep_jobs(scenario, rates, speeds, policies, seeds: int, count: int, *, offset_spread: float = 0.0,
               yaw_spread: float = 0.0, horizon: int = 10) -> list:
    """``(index, job)`` pairs: one job per belt speed [m/s] x rate [objects/s] x seed (0 to
    ``seeds - 1``), each a JSON-ready dict (the scenario as :meth:`Scenario.to_dict` with the
    speed set)."""
    from .engine import POLICIES

    base = scenario.to_dict()
    bad = [p for p in policies if p not in POLICIES]
    if bad or not policies:
        raise InvalidInput(f"policies {bad or policies!r}: choose from {', '.join(POLICIES)}")
    for what, values in (("rate", rates), ("speed", speeds)):
        if not values or any(not (float(x) > 0) for x in values):
            raise InvalidInput(f"{what}s {list(values)!r} must be positive numbers")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InvalidInput(f"seeds = {seeds!r} must be a positive integer")
    jobs = []
    for v in speeds:
        d = json.loads(json.dumps(base))
        d["conveyor"]["speed"] = float(v)
        for r in rates:
            for k in range(seeds):
                jobs.append({"scenario": d, "speed": float(v), "rate": float(r), "seed": k, "count": int(count),
                             "policies": list(policies), "offset_spread": float(offset_spread),
                             "yaw_spread": float(yaw_spread), "horizon": int(horizon)})
    return list(enumerate(jobs))


def _hash(job: dict) -> str:
    return hashlib.sha256(json.dumps(job, sort_keys=True).encode()).hexdigest()[:16]


def run_job(job: dict, index: int = 0) -> dict:
    """One job's record (see the module); an error becomes the record's ``error``."""
    from intercept.models.scenario import Scenario

    from .engine import ModelCache, simulate
    from .sources import poisson_arrivals

    t0 = time.perf_counter()
    rec = {"index": index, "hash": _hash(job), **{k: job[k] for k in ("speed", "rate", "seed", "count", "offset_spread",
                                                                      "yaw_spread", "horizon")}}
    try:
        sc = Scenario.from_dict(job["scenario"])
        rec.update(scenario=sc.name, robot=sc.robot.name, catch=sc.catch, grasp_hold=sc.grasp_hold)
        objs = poisson_arrivals(sc, job["rate"], job["count"], job["seed"], job["offset_spread"], job["yaw_spread"])
        cache = ModelCache(sc)
        rec["results"] = {p: simulate(sc, objs, policy=p, horizon=job["horizon"], cache=cache, progress=False).summary
                          for p in job["policies"]}
    except Exception as exc:  # a job that raises never stops the batch
        rec["error"] = f"{type(exc).__name__}: {exc}"
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _chunk(items: list) -> list:
    return [run_job(job, k) for k, job in items]


def sweep(jobs, out=None, *, workers: int = 1, dask: str | None = None, resume: bool = False,
          progress: bool | None = None) -> list:
    """Run ``jobs`` (:func:`sweep_jobs`) and return every record of the batch (earlier ones from
    ``out`` included on resume). Same pool, Dask path, streaming and resume rules as
    :func:`intercept.verify.verify`.

    Raises:
        InvalidInput: bad workers or dask address; MissingDependency without dask installed.
    """
    from intercept.verify import _init_worker, read_records

    from .progress import progress_bar

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInput(f"workers = {workers!r} must be a positive integer")
    items = [(int(k), j) for k, j in jobs]
    done_records = read_records(out, repair=True) if (out is not None and resume) else []
    done = {(r["index"], r["hash"]) for r in done_records}
    wanted = {(k, _hash(j)) for k, j in items}
    todo = [(k, j) for k, j in items if (k, _hash(j)) not in done]
    kept = [r for r in done_records if (r["index"], r["hash"]) in wanted]
    bar = progress_bar(len(todo), progress, "jobs")
    records: list = []
    fh = None
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        fh = open(out, "a", encoding="utf-8")

    def emit(batch):
        for rec in batch:
            records.append(rec)
            if fh is not None:
                fh.write(json.dumps(rec, separators=(",", ":")) + "\n")
        if fh is not None:
            fh.flush()
        bar.step(len(batch))

    chunks = [[it] for it in todo]
    try:
        if dask is not None:
            _run_dask(chunks, dask, workers, emit)
        elif workers == 1:
            for c in chunks:
                emit(_chunk(c))
        else:
            from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

            with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as ex:
                pending = {ex.submit(_chunk, c) for c in chunks}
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
    return sorted(kept + records, key=lambda r: r["index"])


def _run_dask(chunks, address, workers, emit) -> None:
    from intercept.exceptions import MissingDependency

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
        for fut in as_completed(client.map(_chunk, chunks, pure=False)):
            emit(fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def table(records: list) -> list:
    """Per (speed, rate, policy): the mean picked fraction and picks/min over the seeds."""
    acc: dict = {}
    for r in records:
        for p, s in (r.get("results") or {}).items():
            a = acc.setdefault((r["speed"], r["rate"], p), [0, 0.0, 0.0])
            a[0] += 1
            a[1] += s["picked_fraction"]
            a[2] += s["picks_per_min"]
    return [{"speed": v, "rate": r, "policy": p, "seeds": n, "picked_fraction": f / n, "picks_per_min": m / n}
            for (v, r, p), (n, f, m) in sorted(acc.items())]


def save_sweep_report(records: list, path) -> Path:
    """A figure: picked fraction and picks/min against the rate, per policy, one column per belt
    speed (needs matplotlib)."""
    from intercept.plotting._common import _agg_figure, _output_path, _save

    out = _output_path(path)
    rows = table(records)
    speeds = sorted({r["speed"] for r in rows})
    if not speeds:
        raise InvalidInput("no sweep records with results to draw")
    fig = _agg_figure(figsize=(4.2 * len(speeds), 6.5), dpi=110)
    axes = fig.subplots(2, len(speeds), squeeze=False, sharex="col")
    for j, v in enumerate(speeds):
        for p in sorted({r["policy"] for r in rows}, key=lambda p: ("fifo", "spt", "cycle", "optimal").index(p)):
            pts = sorted((r["rate"], r["picked_fraction"], r["picks_per_min"]) for r in rows if r["speed"] == v and r["policy"] == p)
            x = [a for a, _, _ in pts]
            axes[0][j].plot(x, [b for _, b, _ in pts], "o-", label=p)
            axes[1][j].plot(x, [c for _, _, c in pts], "o-", label=p)
        axes[0][j].set_title(f"belt {v:g} m/s")
        axes[0][j].set_ylabel("picked fraction")
        axes[1][j].set_ylabel("picks / min")
        axes[1][j].set_xlabel("arrival rate [objects/s]")
        axes[0][j].grid(alpha=0.3)
        axes[1][j].grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    _save(fig, out)
    return out

