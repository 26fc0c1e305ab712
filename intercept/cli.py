"""Command line: ``intercept solve``, ``compare``, ``plot``, ``verify``, ``scenarios``.

Bad input exits with code 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .exceptions import InterceptError

__all__ = ["main"]

DEFAULT_SCENARIO = "front-center"


#: Longest word (a run without spaces: a name, a path, a value) an error line shows in full, and
#: the longest error line: a 5,000-character scenario name is cut in the middle.
MAX_WORD = 120
MAX_LINE = 1000


def _one_line(message: str) -> str:
    """``message`` on one line, each word longer than :data:`MAX_WORD` cut in the middle (its
    length said), the whole at most :data:`MAX_LINE` characters."""
    words = []
    for word in " ".join(str(message).splitlines()).split(" "):
        if len(word) > MAX_WORD:
            word = f"{word[:MAX_WORD // 2]}...({len(word)} characters)...{word[-MAX_WORD // 4:]}"
        words.append(word)
    line = " ".join(words)
    return line if len(line) <= MAX_LINE else line[:MAX_LINE - 30] + f"... ({len(line)} characters)"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit 2
        self.exit(2, f"intercept: error: {_one_line(message)}\n")


def _load_scenario(spec: str):
    from .exceptions import InvalidInput
    from .models.scenario import Scenario, preset_names

    if not spec.strip():
        raise InvalidInput(f"empty scenario name {spec!r}: give a preset name (intercept scenarios) or a JSON file")
    if spec in preset_names():
        return Scenario.preset(spec)
    try:
        is_file = Path(spec).exists()
    except OSError:  # e.g. a name longer than a file name may be: not a file
        is_file = False
    if spec.endswith(".json") or is_file:
        return Scenario.from_file(spec)
    return Scenario.preset(spec)  # raises UnknownName listing the presets


#: Version of the JSON the CLI prints (``--json``): bumped when a key changes meaning.
JSON_SCHEMA_VERSION = 1
#: Units of the numbers in the CLI's JSON output.
JSON_UNITS = {
    "s": "m", "catch_time": "s", "position": "m", "q": "rad (m for prismatic joints)", "robot_arrival": "s",
    "object_arrival": "s", "window": "m", "solve_time_s": "s", "wait": "s", "lateness": "s",
    "tracking_distance": "m",
}


def _with_meta(d: dict, scenario) -> dict:
    """A JSON answer with the scenario's name, the schema version and the units."""
    return {"schema_version": JSON_SCHEMA_VERSION, "scenario": scenario.name, **d, "units": JSON_UNITS}


def _apply_overrides(scenario, args):
    """The command line's what-ifs on a loaded scenario: --timing, --swivel, --speed, --detect,
    --t-now, --catch, --hold (each checked by the scenario's own constructors: a bad value names
    itself, and the option it came from)."""
    import dataclasses

    from .exceptions import InvalidInput
    from .models.conveyor import ConveyedObject

    def checked(option: str, make):
        try:
            return make()
        except InvalidInput as exc:
            raise InvalidInput(f"{option}: {exc}") from None

    changes = {}
    if getattr(args, "timing", None) is not None:
        changes["timing"] = args.timing
    if getattr(args, "swivel", None) is not None:
        changes["swivel"] = args.swivel
    if getattr(args, "speed", None) is not None:
        if not (args.speed > 0 and args.speed < float("inf")):
            raise InvalidInput(f"--speed = {args.speed!r} m/s must be a positive finite belt speed")
        changes["conveyor"] = checked(f"--speed {args.speed:g}",
                                      lambda: dataclasses.replace(scenario.conveyor, speed=float(args.speed)))
    if getattr(args, "detect", None) is not None:
        s_d, t_d = args.detect
        changes["obj"] = checked(f"--detect {s_d:g} {t_d:g}", lambda: ConveyedObject(float(s_d), float(t_d)))
    if getattr(args, "t_now", None) is not None:
        changes["t_now"] = float(args.t_now)
    if getattr(args, "catch", None) is not None:
        changes["catch"] = args.catch
    if getattr(args, "hold", None) is not None:
        changes["grasp_hold"] = float(args.hold)
        if args.hold > 0 and getattr(args, "catch", None) is None:
            changes["catch"] = "velocity-matched"  # a hold follows the belt: only a moving catch can
    return scenario.replace(**changes) if changes else scenario


def _add_overrides(parser, *, swivel: bool = True) -> None:
    parser.add_argument("--timing", choices=("trapezoid", "ruckig"), default=None, help="override the scenario's timing law")
    if swivel:
        parser.add_argument("--swivel", choices=("any", "cw", "ccw"), default=None, help="override the base turning rule")
    parser.add_argument("--speed", type=float, default=None, metavar="V", help="override the belt speed [m/s]")
    parser.add_argument("--detect", type=float, nargs=2, default=None, metavar=("S_D", "T_D"),
                        help="override the detection: the object at belt coordinate S_D [m] at time T_D [s]")
    parser.add_argument("--t-now", type=float, default=None, metavar="T", help="override the robot's start time [s]")
    parser.add_argument("--catch", choices=("at-rest", "velocity-matched"), default=None,
                        help="override the catch rule: arrive at rest (the paper's) or moving with the belt")
    parser.add_argument("--hold", type=float, default=None, metavar="SECONDS",
                        help="override grasp_hold: follow the belt for SECONDS after the catch (implies --catch velocity-matched)")


def _fmt(v, unit="", digits=4):
    if v is None:
        return "-"
    return f"{v:.{digits}f}{unit}"


def _cmd_solve(args) -> int:
    from .planner import assess, plan

    scenario = _apply_overrides(_load_scenario(args.scenario), args)
    if args.at is not None:
        from .exceptions import InvalidInput

        if args.method is not None:
            raise InvalidInput(f"--at assesses the robot sent to one point: --method {args.method} does not apply (drop one)")
        a = assess(scenario, args.at, tol=args.tol)
        if args.json:
            print(json.dumps(_with_meta(a.to_dict(), scenario), indent=2))
            return 0
        print(f"scenario {scenario.name}: robot sent to s = {a.s:.4f} m")
        print(f"  mode            {a.mode.value}")
        print(f"  robot arrival   {_fmt(a.robot_arrival, ' s')}")
        print(f"  object arrival  {_fmt(a.object_arrival, ' s')}")
        if a.mode.value == "waiting":
            print(f"  waits           {_fmt(a.wait, ' s')}")
        elif a.mode.value == "tracking":
            print(f"  late by         {_fmt(a.lateness, ' s')} (object {a.tracking_distance:.4f} m further on)")
        return 0
    if args.trajectory is not None and Path(args.trajectory).suffix.lower() not in (".csv", ".json"):
        from .exceptions import InvalidInput

        raise InvalidInput(f"--trajectory {args.trajectory!r}: give a .csv or .json file name")
    if args.events and args.trajectory is None:
        from .exceptions import InvalidInput

        raise InvalidInput("--events adds samples to the trajectory file: give --trajectory FILE.csv|FILE.json too")
    if args.trajectory is not None:
        from .models.trajectory import _check_dt

        _check_dt(args.dt)  # before planning: an NLP may take seconds
    sol = plan(scenario, method=args.method or "newton", tol=args.tol, formulation=args.formulation, solver=args.solver,
               warm_start=args.warm_start, N=args.N)
    if args.trajectory is not None:
        if not sol.found:
            from .exceptions import InvalidInput

            raise InvalidInput(f"--trajectory: no catch, so no trajectory ({sol.message})")
        traj = sol.trajectory(args.dt, events=args.events)
        traj.write(args.trajectory)
        extra = ", the event instants added" if args.events else ""
        print(f"trajectory: {len(traj)} samples every {args.dt:g} s{extra} to {args.trajectory}", file=sys.stderr)
    if args.json:
        d = sol.to_dict()
        if not args.iterates:
            d["details"].pop("iterates", None)
        print(json.dumps(_with_meta(d, scenario), indent=2))
        return 0
    rule = "" if scenario.catch == "at-rest" else (
        f", catch {scenario.catch}" + (f", hold {scenario.grasp_hold:g} s" if scenario.grasp_hold else ""))
    print(f"scenario {scenario.name} ({scenario.robot.name}, belt {scenario.conveyor.speed:g} m/s, "
          f"swivel {scenario.swivel}, branch {scenario.branch}, timing {scenario.timing}{rule}), method {sol.method}")
    print(f"  status          {sol.status.value}")
    if sol.found:
        print(f"  mode            {sol.mode.value}")
        print(f"  catch at s      {sol.s:.5f} m  (tool at {', '.join(f'{x:.4f}' for x in sol.position)} m)")
        print(f"  catch time      {sol.catch_time:.5f} s  (robot {sol.robot_arrival:.5f} s, object {sol.object_arrival:.5f} s)")
        print(f"  swivel          {sol.swivel}")
        print(f"  configuration   {sol.branch}")
        print(f"  joint target    [{', '.join(f'{x:.4f}' for x in sol.q)}] rad")
    else:
        print(f"  reason          {sol.message}")
    if sol.window is not None:
        print(f"  searched window [{sol.window[0]:.4f}, {sol.window[1]:.4f}] m")
    table = sol.details.get("table_evaluations")
    split = "" if not table else f" ({table} for the arrival table, shared by later objects)"
    its = f"{sol.iterations} iteration{'' if sol.iterations == 1 else 's'}"
    print(f"  evaluations     {sol.evaluations} of t_r{split}, {its}, {1e3 * sol.solve_time_s:.1f} ms")
    return 0


def _cmd_plot(args) -> int:
    from .plotting import _output_path, save_scenario_plot

    out = _output_path(args.output)  # checked before planning; ".png" appended if no extension
    scenario = _apply_overrides(_load_scenario(args.scenario), args)
    if args.joints:
        from .plotting import save_joint_plot

        sol = save_joint_plot(scenario, out, dt=args.dt)
        print(f"wrote {out}: {scenario.name}, joint trajectory of the catch at s = {sol.s:.4f} m, t = {sol.catch_time:.4f} s")
        return 0
    sol = save_scenario_plot(scenario, out, method=args.method, tol=args.tol)
    where = f"catch at s = {sol.s:.4f} m, t = {sol.catch_time:.4f} s ({sol.mode.value})" if sol.found else "no solution"
    note = f" (no extension given: {args.output!r} saved as PNG)" if not Path(args.output).suffix else ""
    print(f"wrote {out}{note}: {scenario.name}, {where}")
    return 0


def _compare_runs(scenario, methods: str | None):
    """The (method, NLP options) runs of compare: every search, each NLP formulation x available
    back end, auto; ``methods``: a comma-separated selection ("newton,casadi", "casadi endpoint/ipopt")."""
    from .exceptions import InvalidInput
    from .optim import FORMULATIONS, available_solvers

    runs = [("newton", {}), ("improved", {}), ("bisection", {})]
    if scenario.timing == "trapezoid":  # the NLP models the trapezoid law only
        for formulation in FORMULATIONS:
            if formulation == "endpoint" and scenario.catch == "velocity-matched":
                continue  # the endpoint NLP arrives at rest
            for solver in available_solvers():
                runs.append(("casadi", {"formulation": formulation, "solver": solver}))
    runs.append(("auto", {}))
    if methods is None:
        return runs
    wanted = [m.strip() for m in methods.split(",") if m.strip()]
    picked = []
    for w in wanted:
        hit = [(m, kw) for m, kw in runs if w == m or w == (m if not kw else f"casadi {kw['formulation']}/{kw['solver']}")
               or (kw and w == f"{kw['formulation']}/{kw['solver']}")]
        if not hit:
            known = sorted({m for m, _ in runs} | {f"{kw['formulation']}/{kw['solver']}" for m, kw in runs if kw})
            raise InvalidInput(f"--methods: unknown method {w!r}; known: {', '.join(known)}")
        picked += [h for h in hit if h not in picked]
    if picked and picked[0][0] != "newton":
        picked.insert(0, ("newton", {}))  # the reference the others are compared with
    return picked


def _compare_rows(scenario, tol, methods: str | None = None, progress: bool = False):
    """Every (selected) method on one scenario, the default search first (the reference); a
    progress line (tqdm, cleared when done) on stderr with ``progress``."""
    from .verify import progress_bar

    runs = _compare_runs(scenario, methods)
    scenario.arrival_model.table()  # the arrival table, shared by every method (not in their counts)
    rows, reference = [], None
    bar = progress_bar(len(runs), progress, "method", leave=False)
    try:
        for method, kw in runs:
            label = method if not kw else f"casadi {kw['formulation']}/{kw['solver']}"
            bar.set_description(label)  # drawn at once: an NLP row may take seconds
            row, sol = _compare_row(scenario, tol, method, kw, label, reference)
            reference = sol if reference is None else reference
            rows.append(row)
            bar.update()
    finally:
        bar.close()
    return rows


def _compare_row(scenario, tol, method: str, kw: dict, label: str, reference):
    """One method's row of compare and its Solution (``reference`` None: it is the reference)."""
    from .planner import plan
    from .verify import disagreement

    sol = plan(scenario.replace(), method=method, tol=tol, **kw)
    if method == "auto":
        label = f"auto ({sol.details.get('answered_by')})"
    row = {
        "method": label,
        "status": sol.status.value,
        "catch_time": sol.catch_time,
        "s": sol.s,
        "evaluations": sol.evaluations,
        "nlp_iterations": sol.iterations if method == "casadi" or sol.details.get("answered_by") == "casadi" else None,
        "solve_time_s": sol.solve_time_s,
        "detail": sol.details.get("nlp_status") or sol.details.get("search_status") or "",
        "vs_default": "" if reference is None else disagreement(reference, sol, name=label),
    }
    return row, sol


def _cmd_compare(args) -> int:
    scenario = _apply_overrides(_load_scenario(args.scenario), args)
    progress = sys.stderr.isatty() and not args.quiet
    rows = _compare_rows(scenario, args.tol, args.methods, progress)
    if args.json:
        print(json.dumps(_with_meta({"rows": rows}, scenario), indent=2))
        return 0
    print(f"scenario {scenario.name}: every method (tol {args.tol:g} s for the searches; the arrival table, "
          f"{scenario.arrival_model.table()[0].evaluations} evaluations of t_r, is built once and not counted below)")
    if scenario.timing != "trapezoid":
        print(f"(no NLP rows: the NLP models the trapezoid law, this scenario uses {scenario.timing})")
    print(f"{'method':30s} {'status':12s} {'catch time [s]':>14s} {'s [m]':>9s} {'t_r evals':>9s} {'NLP iters':>9s} {'time [ms]':>10s}")
    for r in rows:
        nit = "-" if r["nlp_iterations"] is None else str(r["nlp_iterations"])
        print(f"{r['method']:30s} {r['status']:12s} {_fmt(r['catch_time'], '', 5):>14s} {_fmt(r['s'], '', 4):>9s} "
              f"{r['evaluations']:>9d} {nit:>9s} {1e3 * r['solve_time_s']:>10.1f}")
    causes = [(r["method"], r["vs_default"]) for r in rows if r["vs_default"]]
    if causes:
        print("disagreements with the default search, newton (catch times more than 1e-3 s apart):")
        for method, why in causes:
            print(f"  {method}: {why}")
    else:
        print("every method agrees with the default search, newton (catch times within 1e-3 s; trajectory NLP: 1 % of the motion)")
    return 0


def _cmd_scenarios(args) -> int:
    from .models.scenario import SCENARIOS_DIR, Scenario, preset_names

    if args.dump is not None:
        # a preset as a template for one's own file: the same schema Scenario.from_file reads
        print(json.dumps(Scenario.preset(args.dump).to_dict(), indent=2))
        return 0
    rows = [(name, json.loads((SCENARIOS_DIR / f"{name}.json").read_text()).get("description", "")) for name in preset_names()]
    if args.json:
        print(json.dumps({"schema_version": JSON_SCHEMA_VERSION,
                          "scenarios": [{"name": n, "description": d} for n, d in rows]}, indent=2))
        return 0
    for name, desc in rows:
        print(f"{name:24s} {desc}")
    return 0


def _verify_inputs(args):
    """(index, scenario dict) pairs from --input (a folder of scenario files or a JSON Lines file)
    or from --scenario with --vary / --count / --seed."""
    from .exceptions import InvalidInput, ScenarioFileError
    from .models.scenario import Scenario
    from .verify import parse_vary, variants

    if args.input is not None:
        path = Path(args.input)
        if path.is_dir():
            files = sorted(path.glob("*.json"))
            if not files:
                raise InvalidInput(f"--input {args.input!r}: no *.json scenario files in that folder")
            return [(k, Scenario.from_file(f).to_dict()) for k, f in enumerate(files)]
        if not path.is_file():
            raise ScenarioFileError(f"--input {args.input!r}: no such file or folder")
        out = []
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                d = json.loads(line)
            except ValueError as exc:
                raise InvalidInput(f"--input {args.input!r} line {n}: not JSON ({exc.msg})") from None
            out.append((len(out), Scenario.from_dict(d, base_dir=path.parent).to_dict()))
        return out
    if args.count is None or args.count < 1:
        raise InvalidInput(f"--count = {args.count!r}: give the number of variants (>= 1), or --input")
    base = _load_scenario(args.scenario).to_dict()
    return list(variants(base, parse_vary(args.vary), args.count, args.seed))


def _cmd_verify(args) -> int:
    from .exceptions import InvalidInput
    from .verify import verify

    if args.workers < 1:
        raise InvalidInput(f"--workers = {args.workers}: give at least 1")
    if args.dense < 2 or args.dense > 200_000:
        raise InvalidInput(f"--dense = {args.dense}: give 2 to 200000 scan points")
    items = _verify_inputs(args)
    progress = None if not args.quiet else False
    if args.report is not None:
        from .plotting import _output_path

        args.report = str(_output_path(args.report))  # checked before the batch runs
    if args.parquet is not None:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InvalidInput("--parquet needs pyarrow (pip install pyarrow); the JSON Lines file (-o) has every record") from None
    if (args.report or args.parquet) and not args.output:
        raise InvalidInput("--report and --parquet read the records back: give -o OUT.jsonl too")
    if (args.resume or args.overwrite) and not args.output:
        raise InvalidInput(f"{'--resume' if args.resume else '--overwrite'} is about the records file: give -o OUT.jsonl too")
    summary = verify(items, args.output, workers=args.workers, dask=args.dask, resume=args.resume,
                     progress=progress, dense_points=args.dense, overwrite=args.overwrite)
    print(summary.text())
    if args.output:
        print(f"records: {args.output}")
        if args.parquet or args.report:
            from .verify import read_records, save_report, write_parquet

            from .verify import _hash

            wanted = {(k, _hash(d)) for k, d in items}
            records = [r for r in read_records(args.output) if (r["index"], r["hash"]) in wanted]  # this batch
            if args.parquet:
                print(f"parquet: {write_parquet(records, args.parquet)}")
            if args.report:
                print(f"report: {save_report(records, args.report)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .optim import FORMULATIONS, KNOWN_SOLVERS, WARM_STARTS
    from .planner import METHODS

    from . import __version__

    p = _Parser(prog="intercept", description="Minimum-time interception of an object on a conveyor belt by a robot arm.")
    p.add_argument("--version", action="version", version=f"intercept {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    s = sub.add_parser("solve", help="plan the earliest catch of a scenario")
    s.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"preset name or JSON file (default {DEFAULT_SCENARIO})")
    s.add_argument("--method", default=None, choices=METHODS,
                   help="newton: safeguarded Newton on the table's bracket (default, fewest t_r evaluations); "
                        "improved: paper Alg. 4.2; bisection: Alg. 4.1; casadi: the NLP; auto: the search "
                        "with the NLP as a fallback when it cannot stand behind its answer")
    _add_overrides(s)
    s.add_argument("--tol", type=float, default=1e-4, help="tolerance on |t_o - t_r| in s (default 1e-4)")
    s.add_argument("--at", type=float, default=None, metavar="S", help="instead of planning, assess a robot sent to belt point S [m]")
    s.add_argument("--formulation", default=None, choices=FORMULATIONS,
                   help="NLP formulation (methods casadi, auto; default endpoint, trajectory under --catch velocity-matched)")
    s.add_argument("--solver", default="ipopt", choices=KNOWN_SOLVERS, help="NLP back end (methods casadi, auto)")
    s.add_argument("--warm-start", default="search", choices=WARM_STARTS, help="NLP initial guess: the search's answer or cold from q0")
    s.add_argument("-N", type=int, default=40, help="intervals of the trajectory formulation (default 40)")
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    s.add_argument("--iterates", action="store_true", help="with --json, include the search iterates")
    s.add_argument("--trajectory", default=None, metavar="FILE.csv|FILE.json",
                   help="write the catch's joint trajectory (approach and wait, sampled every --dt)")
    s.add_argument("--dt", type=float, default=0.004, help="with --trajectory: sampling period [s] (default 0.004: 250 Hz)")
    s.add_argument("--events", action="store_true",
                   help="with --trajectory: add the event instants (arrival, catch, ...) as extra samples between the cycles")
    s.set_defaults(func=_cmd_solve)
    pl = sub.add_parser("plot", help="draw t_r, t_o, the admissible region and the search (paper Fig. 3/5)")
    pl.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"preset name or JSON file (default {DEFAULT_SCENARIO})")
    pl.add_argument("--method", default="newton", choices=("newton", "improved", "bisection"),
                    help="the search whose evaluations are drawn: newton (default, as solve's), improved "
                         "(Alg. 4.2, the paper's picture) or bisection (Alg. 4.1)")
    _add_overrides(pl)
    pl.add_argument("--tol", type=float, default=1e-4, help="tolerance on |t_o - t_r| in s (default 1e-4)")
    pl.add_argument("-o", "--output", required=True, metavar="FILE.png", help="image file to write (png, svg, pdf)")
    pl.add_argument("--joints", action="store_true", help="draw the catch's joint trajectory (q, qd, qdd against their limits) instead")
    pl.add_argument("--dt", type=float, default=0.004, help="with --joints: sampling period [s] (default 0.004)")
    pl.set_defaults(func=_cmd_plot)
    c = sub.add_parser("compare", help="run every method on one scenario and print a table")
    c.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"preset name or JSON file (default {DEFAULT_SCENARIO})")
    _add_overrides(c)
    c.add_argument("--tol", type=float, default=1e-4, help="tolerance on |t_o - t_r| in s (default 1e-4)")
    c.add_argument("--json", action="store_true", help="print the table as JSON")
    c.add_argument("--methods", "--method", dest="methods", default=None, metavar="LIST",
                   help="comma-separated methods to run, e.g. newton,improved,endpoint/fatrop (default: all; the "
                        "default search, newton, always runs first as the reference)")
    c.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    c.set_defaults(func=_cmd_compare)
    v = sub.add_parser("verify", help="check the planner against a dense scan and the NLP on many scenarios")
    v.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"the scenario to vary (default {DEFAULT_SCENARIO})")
    v.add_argument("--vary", default="", metavar="SPEC",
                   help="what to vary, e.g. speed=0.2:2.0,start=random,detect=-0.8:-0.3,swivel=any|cw|ccw,"
                        "timing=trapezoid|ruckig,t_now=0:0.3,branch=any|start")
    v.add_argument("--count", type=int, default=None, help="number of variants")
    v.add_argument("--seed", type=int, default=0, help="seed of the variants (default 0)")
    v.add_argument("--input", default=None, metavar="DIR|FILE.jsonl", help="scenarios from a folder of JSON files or a JSON Lines file instead")
    v.add_argument("-o", "--output", default=None, metavar="OUT.jsonl", help="JSON Lines file the records stream to")
    v.add_argument("--resume", action="store_true",
                   help="skip the scenarios already recorded in --output (which must hold this batch's records only)")
    v.add_argument("--overwrite", action="store_true", help="replace an existing --output file (else it is refused)")
    v.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    v.add_argument("--dask", default=None, metavar="ADDRESS|local", help="run on a Dask cluster (needs the dask extra)")
    v.add_argument("--dense", type=int, default=2001, help="points of the reference scan (default 2001)")
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    v.add_argument("--report", default=None, metavar="FILE.png", help="a figure: regret histogram, verdicts, the worst cases (needs matplotlib)")
    v.add_argument("--parquet", default=None, metavar="FILE.parquet", help="also write the records as Parquet (needs pyarrow)")
    v.set_defaults(func=_cmd_verify)
    sc = sub.add_parser("scenarios", help="list the shipped scenarios")
    sc.add_argument("--json", action="store_true", help="print the list as JSON")
    sc.add_argument("--dump", default=None, metavar="NAME", help="print preset NAME as a scenario file (a template)")
    sc.set_defaults(func=_cmd_scenarios)
    from .cli_stream import add_parser as _add_stream  # intercept stream (its own module)

    _add_stream(sub)
    return p


#: Options whose value is a number, possibly negative in scientific notation (argparse takes
#: "-1e-3" for an option, not a value: it only knows plain negative numbers like "-0.001").
_NUMBER_OPTIONS = ("--at", "--tol", "--speed", "--t-now", "--hold")


def _join_number_options(argv: list[str]) -> list[str]:
    """``["--at", "-1e-3"]`` -> ``["--at=-1e-3"]`` for the options that take a number."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token == "--":
            out.extend(argv[i:])
            break
        if token in _NUMBER_OPTIONS and i + 1 < len(argv):
            try:
                float(argv[i + 1])
            except ValueError:
                pass
            else:
                out.append(f"{token}={argv[i + 1]}")
                i += 2
                continue
        out.append(token)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):  # a name with a lone surrogate prints escaped
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError):  # not a text stream we may reconfigure
            pass
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(_join_number_options(argv))
    if args.command is None:
        print("intercept: error: no command given; use one of: solve, compare, plot, verify, scenarios "
              "(intercept --help)", file=sys.stderr)
        return 2
    previous = _take_ctrl_c()
    try:
        return _run(args)
    finally:
        if previous is not None:
            import signal

            signal.signal(signal.SIGINT, previous)


def _take_ctrl_c():
    """Make Ctrl-C (SIGINT) stop the command (exit 130) from its first instruction: a process
    started with SIGINT ignored (a ``&`` job of a non-interactive shell) would otherwise ignore it
    until an NLP solve's guard put a handler in place, and finish its answer. Returns the handler
    to restore (None: nothing changed)."""
    import signal

    try:
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            return signal.signal(signal.SIGINT, signal.default_int_handler)
    except ValueError:  # not the main thread: only the main thread takes signals
        pass
    return None


def _run(args) -> int:
    """One parsed command, its errors as exit codes (see the module's docstring)."""
    try:
        return args.func(args)
    except InterceptError as exc:
        print(f"intercept: error: {_one_line(str(exc))}", file=sys.stderr)  # exactly one line on stderr
        return 2
    except KeyboardInterrupt:
        print("intercept: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (e.g. `| head`): nothing more to say
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 141
    except OSError as exc:  # a file that cannot be written or read (full disk, name too long)
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"intercept: error: {_one_line(f'{exc.strerror or exc}{where}')}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
