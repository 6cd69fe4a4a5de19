"""The ``insfmu`` command: build FMUs, run and validate scenarios, describe an FMU.

Every command only calls library functions; bad input ends with exit code 2 and a
one-paragraph message, a failed simulation with exit code 1.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from fractions import Fraction
from pathlib import Path

from insfmu.cosim.interrupts import leave
from insfmu.cosim.progress import Progress

EPILOG = "Scenarios are SSP 1.0: a folder with SystemStructure.ssd, a bare .ssd or a zipped .ssp."


def _load(args):
    """The scenario of ``args``, its ``--set`` and ``--stop-time`` applied, each value checked
    against its domain (:mod:`insfmu.cosim.preflight`)."""
    from insfmu.cosim import preflight, ssp
    scenario = ssp.load(args.scenario, getattr(args, "allow_outside_sources", False), getattr(args, "fmus", None))
    preflight.check_bound(scenario)
    overrides: dict = {}
    for text in getattr(args, "set", None) or []:
        component, parameter, value = ssp.parse_override(scenario, text)
        preflight.check_override(scenario, component, parameter, value, text)
        overrides.setdefault(component, {})[parameter] = value
    if overrides:
        scenario = scenario.with_parameters(overrides)
    if getattr(args, "stop_time", None) is not None:
        try:
            stop = Fraction(args.stop_time)
        except ValueError:
            raise ssp.SspError(f"--stop-time {args.stop_time!r} is not a number") from None
        scenario = dataclasses.replace(scenario, stop_time=stop)
    return scenario


def cmd_build(args) -> int:
    from insfmu.fmi.build import build_all
    folders = [Path(f) for f in args.folders] or None
    for path in build_all(Path(args.dest), folders):
        print(path)
    return 0


def _warn(command: str, estimate):
    """Print the preflight's warnings (:func:`insfmu.cosim.preflight.check`); the estimate."""
    for warning in estimate.warnings:
        print(f"insfmu {command}: warning: {warning}", file=sys.stderr)
    return estimate


def cmd_run(args) -> int:
    from insfmu.cosim.interrupts import EXIT_CODES, caught
    from insfmu.cosim.master import Interrupted, SimulationError, check_fmus, run
    from insfmu.cosim.outfolder import OutputFolder, default_folder
    from insfmu.cosim.preflight import check
    from insfmu.cosim.results import estimated_csv_bytes, write_run
    from insfmu.cosim.schedule import make_schedule
    from insfmu.cosim.ssp import SspError
    from insfmu.fmi.seeding import MAX_SEED
    from insfmu.numerics.jit import mark_compiled
    scenario = _load(args)
    if args.seed is not None:
        if not 0 <= args.seed <= MAX_SEED:
            raise SspError(f"--seed {args.seed}: give an integer in [0, {MAX_SEED}] "
                           f"(the FMUs' parameter seed is an FMI Integer)")
        scenario = dataclasses.replace(scenario, seed=args.seed)
    schedule = make_schedule(scenario)  # refuse a bad schedule before any FMU is loaded
    _warn("run", check(scenario))  # the run's size and every block built from its values
    check_fmus(scenario)
    out = default_folder(args.out, scenario.name)
    needs = (estimated_csv_bytes(scenario, schedule, args.jacobi), "result.csv")
    compiled = _compile_ahead(scenario)
    with OutputFolder(out, f"insfmu run {scenario.name}", needs=needs) as folder, caught() as stop:
        try:
            result = run(scenario, jacobi=args.jacobi, progress=Progress() if sys.stderr.isatty() else None,
                         stop=stop)
        except SimulationError as error:
            return _failed_run(folder, error, EXIT_CODES[error.signal] if isinstance(error, Interrupted) else 1)
        try:
            write_run(out, result)
        except OSError as error:
            return _failed_run(folder, SimulationError(f"the run finished but its results could not be written "
                                                       f"to {out}: {error}", result), 1)
        folder.done()
        mark_compiled(compiled)
        _print_summary(result, out, rows=0 if args.report else 40)
        if args.report:
            from insfmu.study.analysis import NonFiniteError, UnpairedEpochs
            from insfmu.study.report import build, text_tables
            print()
            try:
                figures = build(out)
            except (NonFiniteError, UnpairedEpochs) as error:
                raise SspError(f"{out}: the run is written, but cannot be reported: {error}") from None
            print(text_tables(figures))
            print(f"\nreport in {out / 'report.html'} (plots errors_*.png, figures report.json)")
    return 0


def _failed_run(folder, error, code: int) -> int:
    """Mark ``folder`` failed with ``error`` (its rows, if any, in result.partial.csv),
    say so on standard error; returns ``code``."""
    from insfmu.cosim.results import write_partial
    try:
        write_partial(folder.path, error.partial)
    except OSError as problem:
        error = RuntimeError(f"{error}\n(and result.partial.csv could not be written: {problem})")
    folder.failed(str(error))
    what = "the simulation failed" if code == 1 else "stopped"
    print(f"insfmu run: {what} (details in {folder.path / 'failure.txt'}):\n{error}", file=sys.stderr)
    return code


def _compile_ahead(scenario, lanes=(1,)):
    """The marker of this tree's kernels compiled for ``lanes`` runs a block
    (:func:`insfmu.numerics.jit.compiled_marker`); if it is missing, the kernels of
    ``scenario``'s blocks compiled now, in parallel, saying so on stderr
    (:mod:`insfmu.cosim.warmup`)."""
    from insfmu.cosim.interrupts import caught
    from insfmu.cosim.warmup import compile_kernels
    from insfmu.numerics.jit import CACHE, compiled_marker
    from insfmu.study.campaign_file import code_digest
    marker = compiled_marker(code_digest(), lanes)
    if not marker.exists():
        print(f"insfmu: first run of this code on this machine: numba compiles the kernels now, once "
              f"(kept in {CACHE})", file=sys.stderr, flush=True)
        with caught() as stop:
            compile_kernels(scenario, sys.stderr, lanes, stop=stop)
    return marker


def cmd_batch(args) -> int:
    from insfmu.cosim.batch import BatchError, BatchFailure
    from insfmu.cosim.interrupts import EXIT_CODES, caught
    from insfmu.cosim.outfolder import default_folder
    from insfmu.cosim.preflight import check
    from insfmu.cosim.schedule import make_schedule
    from insfmu.numerics.jit import mark_compiled
    from insfmu.study.campaign import LostRuns, lane_groups, run_campaign
    scenario = _load(args)
    make_schedule(scenario)
    for name, value in (("--runs", args.runs), ("--workers", args.workers)):
        if value is not None and value < 1:
            raise BatchError(f"{name} {value}: give at least 1")
    workers = min(args.runs, args.workers or os.cpu_count() or 1)
    _warn("batch", check(scenario, args.runs, workers))
    out = default_folder(args.out, scenario.name, "-batch")
    # a worker of one lane steps contiguous arrays, of more strided ones: other kernel signatures
    lanes = {min(len(group), 2) for group in lane_groups(list(range(args.runs)), workers)}
    compiled = _compile_ahead(scenario, tuple(sorted(lanes)))
    with caught() as stop:
        try:
            campaign = run_campaign(scenario, args.runs, args.seed, args.workers, out,
                                    progress=sys.stderr.isatty(), stop=stop)
        except LostRuns as error:
            print(f"insfmu batch: {error} (in {out / 'failure.txt'})", file=sys.stderr)
            return EXIT_CODES.get(error.signal, 1)
        except BatchFailure as error:
            print(f"insfmu batch: the batch failed (the folder is marked failed): {error}", file=sys.stderr)
            return 1
        except OSError as error:
            print(f"insfmu batch: the results could not be written to {out}: {error} (the folder is marked "
                  f"failed)", file=sys.stderr)
            return 1
    mark_compiled(compiled)
    summary = campaign.summary()
    print(f"{scenario.name}: {len(campaign.seeds)} runs (seeds {campaign.seeds[0]}…{campaign.seeds[-1]}), "
          f"{float(scenario.start_time):g}–{float(scenario.stop_time):g} s, {campaign.wall_time:.1f} s wall, "
          f"{campaign.imu_samples / campaign.wall_time:,.0f} IMU samples/s")
    print(f"\n{'segment (over the runs: median / 95 % / max)':44} {'|δr| m':>24} {'|δv| m/s':>24}")
    for name, spread in summary["segments"].items():
        cells = ["/".join(f"{spread[q][k]:.3g}" for k in ("median", "p95", "max")) for q in ("position", "velocity")]
        print(f"{name:44} {cells[0]:>24} {cells[1]:>24}")
    print(f"\n{'requirement (DESIGN §7)':38} {'limit':>10} {'95 % of runs':>13}  runs passing")
    for name, r in summary["requirements"].items():
        value = "—" if r["value"] is None else f"{r['value']['p95']:.4g}"
        passing = "not measured" if r["pass_fraction"] is None else f"{100 * r['pass_fraction']:.0f} %"
        print(f"{name:38} {r['limit']:10.4g} {value:>13}  {passing} [{r['unit']}]")
    print(f"\nresults in {out}/ (runs.csv: one row per run, envelopes.csv: percentiles over time, batch.json)")
    return 0


def _print_summary(result, out: Path, rows: int = 40) -> None:
    """Steps per component, then each recorded variable's final value and range."""
    print(f"{result.scenario.name}: {float(result.scenario.start_time):g}–{result.time[-1]:g} s, "
          f"{len(result.time)} rows × {len(result.columns)} variables, {result.wall_time:.2f} s wall")
    print(f"{'component':24} {'step [s]':>9} {'doStep calls':>13}")
    for name, count in result.step_counts.items():
        print(f"{name:24} {float(result.schedule.periods[name] * result.schedule.base_step):9g} {count:13d}")
    if rows:
        print(f"\n{'variable':32} {'final':>16} {'min':>16} {'max':>16}")
    for k, column in enumerate(result.columns[:rows]):
        values = result.values[:, k]
        print(f"{column:32} {values[-1]:16.9g} {values.min():16.9g} {values.max():16.9g}")
    if rows and len(result.columns) > rows:
        print(f"… and {len(result.columns) - rows} more in result.csv")
    print(f"\nresults in {out}/ (result.csv, summary.json)")


def cmd_campaign(args) -> int:
    from insfmu.cosim.batch import BatchError
    from insfmu.cosim.outfolder import OutputFolder, folder_name
    from insfmu.numerics.jit import mark_compiled
    from insfmu.study import campaign_cluster, campaign_file
    campaign = campaign_file.load(args.file, args.stop_time)
    if args.workers < 1:
        raise BatchError(f"--workers {args.workers}: give at least 1")
    out = Path(args.out) if args.out else Path("results") / "campaigns" / folder_name(campaign.name)
    where = "in this process" if args.in_process else \
        f"on {args.scheduler or f'a LocalCluster of {args.workers} workers'}"
    print(f"{campaign.path}: {len(campaign.cases)} cases × {campaign.draws} draws, "
          f"{float(campaign.scenario.start_time):g}–{float(campaign.scenario.stop_time):g} s, {where}"
          f"{f', {len(campaign.budgets)} budgets in this process' if campaign.budgets else ''}",
          file=sys.stderr)
    # each case's draws are one batch; a cluster elsewhere compiles on its own machines
    compiled = None if args.scheduler else _compile_ahead(campaign.scenario, (min(campaign.draws, 2),))
    # claimed as a run's folder is, but its stored cases kept: a rerun resumes from them
    with OutputFolder(out, f"insfmu campaign {campaign.name}", clear=("table.csv", "table.parquet")) as folder:
        summary = campaign_cluster.run(campaign, out, workers=args.workers, scheduler=args.scheduler,
                                       in_process=args.in_process, progress=sys.stderr.isatty())
        folder.done()
    if compiled is not None and not summary["failed"]:
        mark_compiled(compiled)
    for budget in summary["budgets"]:
        print(f"budget {budget['parameter']}: passes at {budget['passes']!r}, fails at {budget['fails']!r}"
              f"{' (' + budget['missed'] + ')' if budget['missed'] else ''}, {budget['evaluations']} evaluations"
              f"{'; ' + budget['note'] if budget['note'] else ''}")
    print(f"{summary['run']} cases run, {summary['skipped']} already done, {len(summary['failed'])} failed, "
          f"{summary['wall_time']:.1f} s; results in {out}/ (table.csv, table.parquet, plots/, cases/"
          f"{', budget.csv' if summary['budgets'] else ''})")
    if summary["failed"]:
        print("failed cases (stored with their error; a rerun tries them again):\n"
              + campaign_cluster.failed_message(summary), file=sys.stderr)
        return 1
    return 0


def cmd_validate(args) -> int:
    from insfmu.cosim.preflight import check
    from insfmu.cosim.schedule import make_schedule
    scenario = _load(args)
    schedule = make_schedule(scenario)
    found = _warn("validate", check(scenario))
    print(f"{scenario.origin}: valid; {len(scenario.components)} components, {len(scenario.connections)} "
          f"connections, base step {float(schedule.base_step):g} s, {schedule.n_ticks} ticks, "
          f"order {' → '.join(schedule.order)}")
    for link in schedule.delayed:
        print(f"  cycle broken: {link} reads the previous communication point")
    sampled = sorted({f"{c.end_element} samples {c.start_element}" for c in schedule.sampled})
    if sampled:
        print(f"  slower components step first and sample their source at the step start: {', '.join(sampled)}; "
              f"order of the steps {' → '.join(schedule.step_order)}")
    print(f"  estimated: {found.memory / 2**20:.0f} MiB of memory, {found.seconds:.0f} s of wall time")
    return 0


def cmd_scenario_new(args) -> int:
    from insfmu.cosim import ssp
    from insfmu.cosim.new_scenario import new_scenario, truth_component
    if args.motion is not None:
        truth = truth_component(ssp.load(args.scenario, args.allow_outside_sources, args.fmus))
        if truth is None:
            raise ssp.SspError(f"--motion {args.motion}: {args.scenario} has no single Trajectory component")
        args.set = [f"{truth.name}.motion={args.motion}", *(args.set or [])]
    scenario = _load(args)
    keep = {f"{c}.{p}" for c, p, _ in (ssp.parse_override(scenario, text) for text in args.set or [])}
    written = new_scenario(scenario, args.dest, keep)
    print(f"wrote {written} and its FMUs ({Path(args.dest) / 'fmus'}); the navigation starts on the truth at "
          f"t0 = {float(scenario.start_time):g} s plus the initial errors. Run it with: insfmu run {args.dest}")
    return 0


def cmd_export(args) -> int:
    import zipfile

    from insfmu.cosim.ssp import export, load
    path = export(load(args.scenario, args.allow_outside_sources, args.fmus), args.out)
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    print(f"{path}: {len(names)} files ({', '.join(names)}); runs under insfmu run and libcosim")
    return 0


def cmd_info(args) -> int:
    from insfmu.cosim.ssp import SspError, model_description
    if args.host_env:
        return _print_host_env()
    path = Path(args.fmu)
    if not path.is_file():
        raise SspError(f"{path}: no such FMU file")
    try:
        model = model_description(path)
    except Exception as error:
        raise SspError(f"{path}: not a readable FMU ({error})") from None
    print(f"{model.modelName} (FMI {model.fmiVersion}, {model.generationTool})")
    if model.description:
        print(model.description)
    print(f"{'name':32} {'causality':10} {'type':8} {'start':>14}  description")
    for v in model.modelVariables:
        print(f"{v.name:32} {v.causality:10} {v.type:8} {str(v.start if v.start is not None else ''):>14}  "
              f"{v.description or ''}")
    return 0


def _print_host_env() -> int:
    from insfmu.fmi.host_env import host_environment
    environment = host_environment()
    print("\n".join(environment.lines()))
    for problem in environment.problems:
        print(f"insfmu info --host-env: {problem}", file=sys.stderr)
    return 1 if environment.problems else 0


def cmd_report(args) -> int:
    from insfmu.cosim.outfolder import OutputFolder, check_outcome
    from insfmu.cosim.ssp import SspError
    from insfmu.study.analysis import NonFiniteError, UnpairedEpochs
    from insfmu.study.report import REPORT_FILES, build, text_tables
    folder = Path(args.folder)
    if not folder.is_dir():
        raise SspError(f"{folder}: no such run folder; run the scenario first (insfmu run SCENARIO --out {folder})")
    check_outcome(folder, "run")
    with OutputFolder(folder, "insfmu report", clear=REPORT_FILES, marks=False):
        try:
            figures = build(folder, truth=args.truth, nav=args.nav, isa=args.isa)
        except (FileNotFoundError, KeyError, NonFiniteError, UnpairedEpochs) as error:
            raise SspError(f"{args.folder}: cannot report: {error.args[0]}") from None
    print(text_tables(figures))
    print(f"\nreport in {Path(args.folder) / 'report.html'} (plots errors_*.png, figures report.json)")
    return 0


def cmd_regress(args) -> int:
    from insfmu.cosim.master import SimulationError
    from insfmu.study import regression
    fmus = Path(args.fmus) if args.fmus else None
    try:
        if args.update:
            for line in regression.update(fmus):
                print(line)
            return 0
        problems = regression.check(fmus)
    except regression.RegressionError as error:
        print(f"insfmu regress: {error}", file=sys.stderr)
        return 2
    except SimulationError as error:
        unchanged = " (no reference was written)" if args.update else ""
        print(f"insfmu regress: a case failed{unchanged}:\n{error}", file=sys.stderr)
        return 1
    for line in problems:
        print(line, file=sys.stderr)
    print(f"{len(regression.cases())} regression cases: {'FAILED' if problems else 'as referenced'}")
    return 1 if problems else 0


def _sources(command: argparse.ArgumentParser) -> None:
    """The options that say where a scenario's FMUs are."""
    command.add_argument("--fmus", metavar="DIR",
                         help="take each FMU from this folder (by its file name) instead of the scenario's sources")
    command.add_argument("--allow-outside-sources", action="store_true",
                         help="run FMUs that lie outside the scenario's folder (or archive) and the fmus/ folders "
                              "above it (insfmu.cosim.ssp.source_roots)")


def parser() -> argparse.ArgumentParser:
    main = argparse.ArgumentParser(prog="insfmu", description=__doc__.splitlines()[0], epilog=EPILOG)
    commands = main.add_subparsers(dest="command", required=True)
    build = commands.add_parser("build", help="build every *_slave.py of the FMU folders into .fmu files")
    build.add_argument("--dest", default="fmus", help="output folder (default: fmus)")
    build.add_argument("folders", nargs="*", help="slave folders (default: the four *_fmu folders)")
    build.set_defaults(func=cmd_build)
    run = commands.add_parser("run", help="run a scenario through its FMUs", epilog=EPILOG)
    run.add_argument("scenario")
    run.add_argument("--out", help="output folder (default: results/<scenario name>)")
    run.add_argument("--stop-time", help="stop time [s], overriding the scenario's")
    run.add_argument("--set", action="append", metavar="Component.param=value",
                     help="override a parameter (repeatable)")
    run.add_argument("--seed", type=int, help="run seed (default: the scenario's): every FMU's seed "
                     "that the scenario leaves free or binds to the scenario's run seed")
    run.add_argument("--jacobi", action="store_true", help="Jacobi instead of Gauss-Seidel coupling")
    run.add_argument("--report", action="store_true",
                     help="then write the report (insfmu report) and print its tables")
    _sources(run)
    run.set_defaults(func=cmd_run)
    batch = commands.add_parser(
        "batch", help="Monte Carlo: N runs on the batch engine (the FMUs' block code, in-process, all runs at once)",
        epilog=EPILOG)
    batch.add_argument("scenario")
    batch.add_argument("--runs", type=int, required=True, help="number of runs N")
    batch.add_argument("--seed", type=int, help="run seed of run 0 (run k: seed + k; default: the scenario's)")
    batch.add_argument("--workers", type=int, help="processes (default: one per core)")
    batch.add_argument("--out", help="output folder (default: results/<scenario name>-batch)")
    batch.add_argument("--stop-time", help="stop time [s], overriding the scenario's")
    batch.add_argument("--set", action="append", metavar="Component.param=value",
                       help="override a parameter (repeatable)")
    _sources(batch)
    batch.set_defaults(func=cmd_batch)
    campaign = commands.add_parser(
        "campaign", help="run a campaign file (sweeps, grids, Monte Carlo draws) on dask, case by case")
    campaign.add_argument("file", help="a campaign file (TOML: insfmu/campaign_file.py)")
    campaign.add_argument("--out", help="output folder (default: results/campaigns/<file name>)")
    campaign.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default: 2)")
    campaign.add_argument("--stop-time", type=float, default=None,
                          help="cut every case's window at T [s] (a short trial of the file; other definitions, "
                               "stored apart)")
    where = campaign.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of a running dask scheduler (tcp://host:8786) instead")
    where.add_argument("--in-process", action="store_true", help="run the cases one by one in this process")
    campaign.set_defaults(func=cmd_campaign)
    validate = commands.add_parser("validate", help="check a scenario against the schemas and the FMUs",
                                   epilog=EPILOG)
    validate.add_argument("scenario")
    validate.add_argument("--set", action="append", metavar="Component.param=value")
    validate.add_argument("--stop-time")
    _sources(validate)
    validate.set_defaults(func=cmd_validate)
    report = commands.add_parser("report", help="errors against the truth, requirement table, plots, report.html")
    report.add_argument("folder", help="a run's output folder (result.csv, summary.json)")
    report.add_argument("--truth", default="Trajectory", help="truth component (default: Trajectory)")
    report.add_argument("--nav", default="Strapdown", help="navigation component (default: Strapdown)")
    report.add_argument("--isa", default="ImuSensor", help="ISA component for the sensor checks (default: ImuSensor)")
    report.set_defaults(func=cmd_report)
    regress = commands.add_parser("regress", help="re-run scenarios/reference/cases.json and compare with the references")
    regress.add_argument("--update", action="store_true", help="rewrite the references, printing what changed")
    regress.add_argument("--fmus", help="take the FMUs from this folder instead of the scenarios' sources")
    regress.set_defaults(func=cmd_regress)
    scenario = commands.add_parser("scenario", help="write scenarios")
    scenario_commands = scenario.add_subparsers(dest="scenario_command", required=True)
    new = scenario_commands.add_parser(
        "new", help="write a scenario folder that runs wherever it is: its FMUs copied in, the navigation's "
                    "hand-over state derived from the truth", epilog=EPILOG)
    new.add_argument("dest", help="the folder to write (new or empty)")
    new.add_argument("--from", dest="scenario", default=str(Path(__file__).resolve().parents[1] / "scenarios" /
                                                              "aldebaran"),
                     help="the base scenario (default: scenarios/aldebaran)")
    new.add_argument("--motion", help="the truth motion (the Trajectory's parameter motion: aldebaran, stationary, "
                                      "rotation, coning, sculling, circular_orbit, replay)")
    new.add_argument("--set", action="append", metavar="Component.param=value",
                     help="bind a parameter (repeatable); a Strapdown hand-over value set here is kept")
    new.add_argument("--stop-time", help="stop time [s]")
    _sources(new)
    new.set_defaults(func=cmd_scenario_new)
    export = commands.add_parser("export", help="pack a scenario and its FMUs into one .ssp archive", epilog=EPILOG)
    export.add_argument("scenario")
    export.add_argument("out", help="the archive to write (name ending in .ssp)")
    _sources(export)
    export.set_defaults(func=cmd_export)
    info = commands.add_parser("info", help="list an FMU's variables, or what a non-Python host needs")
    what = info.add_mutually_exclusive_group(required=True)
    what.add_argument("fmu", nargs="?", help="an .fmu file: list its variables")
    what.add_argument("--host-env", action="store_true",
                      help="print what a non-Python FMI host (C, Simulink, ...) needs on Linux to run the FMUs "
                           "with this Python, as shell lines")
    info.set_defaults(func=cmd_info)
    return main


def main(argv: list[str] | None = None) -> int:
    from insfmu.cosim.batch import BatchError
    from insfmu.cosim.interrupts import EXIT_CODES, CompilationInterrupted
    from insfmu.cosim.outfolder import OutputError
    from insfmu.cosim.schedule import ScheduleError
    from insfmu.cosim.ssp import SspError
    from insfmu.fmi.build import BuildError
    from insfmu.fmi.bundles import BundleError
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except (SspError, ScheduleError, BuildError, BatchError, BundleError, OutputError) as error:
        print(f"insfmu {args.command}: {error}", file=sys.stderr)
        return 2
    except CompilationInterrupted as error:
        print(f"insfmu {args.command}: {error}", file=sys.stderr)
        return EXIT_CODES[error.signal]
    except KeyboardInterrupt:  # outside a run's ticks (a run stops between them: insfmu.cosim.interrupts)
        print(f"insfmu {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout left (e.g. `| head`): nothing to report
        sys.stderr.close()
        return 0


def entry() -> None:
    """The ``insfmu`` console script: :func:`main`, then :func:`leave`."""
    leave(main())


if __name__ == "__main__":
    entry()
