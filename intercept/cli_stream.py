"""``intercept stream``: a pick-and-place cell on a stream of objects (see :mod:`intercept.stream`).

Registered by :mod:`intercept.cli` (``add_parser``); bad input exits with code 2 and one line on
stderr, as every command does.
"""

from __future__ import annotations

import json

__all__ = ["add_parser"]


def _floats(text: str, what: str) -> list:
    from .exceptions import InvalidInput

    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InvalidInput(f"{what} {text!r}: give comma-separated numbers") from None
    if not out:
        raise InvalidInput(f"{what} {text!r}: give comma-separated numbers")
    return out


def add_parser(sub) -> None:
    """Add the ``stream`` command to the ``intercept`` sub-parsers ``sub``."""
    from .cli import DEFAULT_SCENARIO, _add_overrides
    from .stream import POLICIES

    p = sub.add_parser("stream", help="a pick-and-place cell on a stream of objects: policies, losses, picks per minute")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"preset name or JSON file (default {DEFAULT_SCENARIO})")
    _add_overrides(p)
    p.add_argument("--release", type=float, default=None, metavar="SECONDS", help="override the cell's release time [s]")
    src = p.add_argument_group("objects (a file, or a seeded generator)")
    src.add_argument("--objects", default=None, metavar="FILE", help="objects from a JSON Lines or .csv file (id, s_detect, t_detect, offset, yaw)")
    src.add_argument("--rate", type=float, default=None, metavar="R", help="Poisson arrivals at R objects/s")
    src.add_argument("--periodic", type=float, default=None, metavar="PITCH", help="periodic arrivals PITCH m apart on the belt instead")
    src.add_argument("--jitter", type=float, default=0.0, metavar="J", help="with --periodic: each object moved along the belt within +-J/2 m")
    src.add_argument("--count", type=int, default=None, metavar="N", help="number of generated objects")
    src.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the generator (default 0)")
    src.add_argument("--offset-spread", type=float, default=0.0, metavar="W", help="offsets across the belt uniform in +-W/2 m")
    src.add_argument("--yaw-spread", type=float, default=0.0, metavar="Y", help="grasp yaws uniform in +-Y/2 rad")
    p.add_argument("--policy", default="cycle", choices=POLICIES, help="which object next (default cycle)")
    p.add_argument("--horizon", type=int, default=10, metavar="K", help="objects the optimal policy sequences (default 10)")
    p.add_argument("--compare", action="store_true", help="run every policy on the same arrivals and print a table")
    p.add_argument("--json", action="store_true", help="print the summary (or the table) as JSON")
    p.add_argument("-o", "--output", default=None, metavar="RECORDS.jsonl", help="write the records (one per object; with --sweep: one per job)")
    p.add_argument("--plot", default=None, metavar="RUN.png", help="draw the run as a space-time diagram (needs matplotlib)")
    p.add_argument("--trajectory", default=None, metavar="RUN.csv", help="write the whole run's joint trajectory, sampled every --dt")
    p.add_argument("--dt", type=float, default=0.004, help="with --trajectory: sampling period [s] (default 0.004)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    sw = p.add_argument_group("a sweep on the worker pool of intercept verify")
    sw.add_argument("--sweep", action="store_true", help="rates x speeds x policies x seeds of Poisson arrivals (--count each)")
    sw.add_argument("--rates", default=None, metavar="LIST", help="arrival rates [objects/s], e.g. 0.5,1,1.5")
    sw.add_argument("--speeds", default=None, metavar="LIST", help="belt speeds [m/s] (default: the scenario's)")
    sw.add_argument("--policies", default=",".join(POLICIES), metavar="LIST", help="policies (default all)")
    sw.add_argument("--seeds", type=int, default=3, metavar="N", help="seeds 0..N-1 per rate and speed (default 3)")
    sw.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    sw.add_argument("--dask", default=None, metavar="ADDRESS|local", help="run on a Dask cluster (needs the dask extra)")
    sw.add_argument("--resume", action="store_true", help="skip the jobs already recorded in --output")
    sw.add_argument("--report", default=None, metavar="FILE.png", help="a figure of the sweep: picked fraction and picks/min against the rate")
    p.set_defaults(func=_cmd_stream)


def _scenario(args):
    from .cli import _apply_overrides, _load_scenario
    from .models.cell import Cell

    sc = _apply_overrides(_load_scenario(args.scenario), args)
    if args.release is not None:
        cell = sc.cell or Cell()
        sc = sc.replace(cell=Cell(place=cell.place, release_time=args.release))
    return sc


def _objects(sc, args):
    from .exceptions import InvalidInput
    from .stream import periodic_arrivals, poisson_arrivals, read_objects

    generated = args.rate is not None or args.periodic is not None
    if args.objects is not None:
        if generated or args.count is not None:
            raise InvalidInput("--objects reads the objects from a file: not with --rate, --periodic or --count")
        return read_objects(args.objects), f"{args.objects}"
    if args.rate is not None and args.periodic is not None:
        raise InvalidInput("give --rate (Poisson) or --periodic PITCH, not both")
    if not generated:
        raise InvalidInput("no objects: give --objects FILE, or --rate R (or --periodic PITCH) with --count N")
    if args.count is None:
        raise InvalidInput("--rate/--periodic need --count N (the number of objects)")
    if args.rate is not None:
        objs = poisson_arrivals(sc, args.rate, args.count, args.seed, args.offset_spread, args.yaw_spread)
        what = f"{args.count} Poisson arrivals at {args.rate:g}/s"
    else:
        objs = periodic_arrivals(sc, args.periodic, args.count, args.seed, args.jitter, args.offset_spread, args.yaw_spread)
        what = f"{args.count} periodic arrivals {args.periodic:g} m apart"
    extra = [f"offsets +-{args.offset_spread / 2:g} m" if args.offset_spread else "", f"yaws +-{args.yaw_spread / 2:g} rad" if args.yaw_spread else ""]
    return objs, what + f" (seed {args.seed}" + "".join(f", {e}" for e in extra if e) + ")"


def _header(sc) -> str:
    cell = sc.cell
    place = "q0" if cell is None or cell.place is None else "its own place"
    rule = sc.catch + (f", hold {sc.grasp_hold:g} s" if sc.grasp_hold else "")
    return (f"scenario {sc.name} ({sc.robot.name}, belt {sc.conveyor.speed:g} m/s, {rule}, timing {sc.timing}; "
            f"place {place}, release {cell.release_time if cell else 0:g} s)")


def _line(s: dict) -> str:
    d = s["decision_time_ms"]
    dec = "-" if d["p50"] is None else f"{d['p50']:.2f} / {d['p99']:.2f}"
    return (f"{s['policy']:8s} {s['picked']:7d} {s['lost']:6d} {100 * s['picked_fraction']:8.1f} "
            f"{s['picks_per_min']:10.1f} {100 * s['utilisation']:8.1f} {dec:>16s}")


TABLE_HEAD = f"{'policy':8s} {'picked':>7s} {'lost':>6s} {'picked%':>8s} {'picks/min':>10s} {'busy%':>8s} {'decide p50/p99 ms':>16s}"


def _cmd_stream(args) -> int:
    from .exceptions import InvalidInput
    from .stream import POLICIES, ModelCache, simulate

    if args.dt is not None and not (args.dt > 0):
        raise InvalidInput(f"--dt = {args.dt!r} s must be a positive sampling period")
    sc = _scenario(args)
    if args.sweep:
        return _cmd_sweep(sc, args)
    objs, what = _objects(sc, args)
    progress = False if args.quiet else None
    cache = ModelCache(sc)
    policies = POLICIES if args.compare else (args.policy,)
    runs = {p: simulate(sc, objs, policy=p, horizon=args.horizon, progress=progress, cache=cache) for p in policies}
    main = runs[args.policy] if args.policy in runs else runs[policies[-1]]
    if args.output:
        main.to_jsonl(args.output)
    if args.trajectory:
        main.trajectory(args.dt).write(args.trajectory)
    if args.plot:
        from .plotting.stream import save_stream_plot

        save_stream_plot(main, args.plot)
    if args.json:
        from .cli import JSON_SCHEMA_VERSION

        body = {"schema_version": JSON_SCHEMA_VERSION, "scenario": sc.name, "objects": what}
        body.update({"compare": [r.summary for r in runs.values()]} if args.compare else {"summary": main.summary})
        print(json.dumps(body))
        return 0
    print(_header(sc))
    print(f"objects: {what}")
    print(TABLE_HEAD)
    for r in runs.values():
        print(_line(r.summary))
    if args.compare:
        s = {p: r.summary["picked"] for p, r in runs.items()}
        for p in ("cycle", "optimal"):
            gains = [f"{100 * (s[p] / s[b] - 1):+.1f} % picks over {b}" for b in ("fifo", "spt") if s[b]]
            print(f"  {p}: " + ", ".join(gains))
    for what_, path in (("records", args.output), ("trajectory", args.trajectory), ("plot", args.plot)):
        if path:
            print(f"{what_}: {path}" + (f" (policy {main.summary['policy']})" if args.compare else ""))
    return 0


def _cmd_sweep(sc, args) -> int:
    from .exceptions import InvalidInput
    from .stream.sweep import save_sweep_report, sweep, sweep_jobs, table

    if args.rates is None or args.count is None:
        raise InvalidInput("--sweep needs --rates LIST and --count N")
    if args.objects is not None or args.rate is not None or args.periodic is not None:
        raise InvalidInput("--sweep draws Poisson arrivals per job: not with --objects, --rate or --periodic")
    if args.resume and not args.output:
        raise InvalidInput("--resume needs -o/--output (the records to resume from)")
    speeds = _floats(args.speeds, "--speeds") if args.speeds else [sc.conveyor.speed]
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    jobs = sweep_jobs(sc, _floats(args.rates, "--rates"), speeds, policies, args.seeds, args.count,
                      offset_spread=args.offset_spread, yaw_spread=args.yaw_spread, horizon=args.horizon)
    records = sweep(jobs, args.output, workers=args.workers, dask=args.dask, resume=args.resume,
                    progress=False if args.quiet else None)
    rows = table(records)
    errors = [r for r in records if "error" in r]
    report = str(save_sweep_report(records, args.report)) if args.report else None
    if args.json:
        print(json.dumps({"scenario": sc.name, "jobs": len(records), "errors": len(errors), "table": rows, "report": report}))
    else:
        print(_header(sc))
        print(f"{len(records)} jobs ({len(errors)} errors), {args.count} objects each")
        print(f"{'speed':>6s} {'rate':>6s} {'policy':8s} {'seeds':>5s} {'picked%':>8s} {'picks/min':>10s}")
        for r in rows:
            print(f"{r['speed']:6g} {r['rate']:6g} {r['policy']:8s} {r['seeds']:5d} {100 * r['picked_fraction']:8.1f} "
                  f"{r['picks_per_min']:10.1f}")
        for r in errors[:3]:
            print(f"  error in job {r['index']}: {r['error']}")
        if report:
            print(f"report: {report}")
    return 0
