"""Run a campaign file on dask.distributed: one task per case, results stored as they finish.

Each case's draws are one batch of the batch engine (:func:`insfmu.cosim.batch.run_lanes`
with a :class:`insfmu.study.campaign.FigureReducer`): one lane per draw, run seeds
``seed``, ``seed + 1``, … The cases run on a dask cluster: a ``LocalCluster`` of
``workers`` processes on this machine by default, or the scheduler at ``scheduler``
(``tcp://host:8786``; start one with ``dask scheduler`` and workers with
``dask worker tcp://host:8786`` on each machine, each with this project installed).

Storage, in the output folder:

* ``cases/<case>-<key>.json`` per case, written atomically as it finishes: its
  definition (:func:`insfmu.study.campaign_file.definition`), its rows or its error;
* a rerun skips every case whose stored definition is the same and has no error, and
  runs the others (a changed value, scenario or code gives another key);
* a case that raises is stored with its error and the others go on; a task lost with
  its worker is run again by dask (``retries``);
* ``table.csv`` and ``table.parquet``: a row per case and draw (case, swept parameters,
  draw, seed, figures), in the file's case order; ``plots/`` each figure against each
  swept parameter (median and range of the draws);
* ``budget.csv``: for each ``[[budget]]``, the largest value found that meets every
  requirement in every draw, and the smallest that does not (:func:`bisect`, its cases
  stored as the others).

Public: :func:`run`, :func:`run_case`, :func:`bisect`, :func:`table_columns`, :func:`write_table`,
:func:`write_budgets`, :data:`FIGURES_PLOTTED`.
"""
from __future__ import annotations

import csv
import json
import sys
import time as wallclock
from pathlib import Path
from typing import Sequence

import numpy as np

from insfmu.cosim.atomic import atomic_write
from insfmu.cosim.batch import run_lanes, run_seeds
from insfmu.cosim.scenario import Scenario
from insfmu.study.campaign import FigureReducer, _isa
from insfmu.study.campaign_file import Budget, CampaignFile, Case, code_digest, definition, definition_key

#: figures drawn against each swept parameter (columns of the table)
FIGURES_PLOTTED = ("whole run.position", "whole run.velocity", "whole run.roll", "whole run.pitch", "whole run.yaw")


def run_case(scenario: Scenario, seeds: Sequence[int], segments: Sequence[str] | None) -> list[dict]:
    """The figures of each draw of one case, flattened: ``segment.quantity``, the
    requirements' values and verdicts, the final errors."""
    reducer = FigureReducer(len(seeds), float(scenario.start_time), float(scenario.stop_time))
    run_lanes(scenario, list(seeds), [reducer])
    isa = _isa(scenario)
    rows = []
    for lane, seed in enumerate(seeds):
        figures = reducer.figures(lane, isa)
        row = {"seed": int(seed)}
        for name, segment in figures["segments"].items():
            if segments is None or name in segments:
                row.update({f"{name}.{q}": v for q, v in segment.items()})
        for requirement in figures["requirements"]:
            row[f"requirement.{requirement['name']}"] = requirement["value"]
            row[f"requirement.{requirement['name']}.passed"] = requirement["passed"]
        row.update({f"final.{q}": v for q, v in figures["final"].items()})
        rows.append(row)
    return rows


def _task(payload: tuple[Scenario, list[int], tuple[str, ...] | None]) -> dict:
    """A case on a worker: its rows, or the error it raised (the campaign goes on)."""
    scenario, seeds, segments = payload
    started = wallclock.perf_counter()
    try:
        return {"rows": run_case(scenario, seeds, segments), "error": None,
                "wall_time": wallclock.perf_counter() - started}
    except Exception as error:   # a case's failure is data: stored with the case
        return {"rows": None, "error": f"{type(error).__name__}: {error}",
                "wall_time": wallclock.perf_counter() - started}


def _stored(path: Path, expected: dict) -> dict | None:
    """The stored result at ``path`` if its definition is ``expected`` and it succeeded."""
    try:
        stored = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return stored if stored.get("definition") == expected and stored.get("error") is None else None


def run(campaign: CampaignFile, out: Path, workers: int = 2, scheduler: str | None = None,
        in_process: bool = False, progress: bool = False) -> dict:
    """Run the cases of ``campaign`` not stored yet in ``out``; write the table and the
    plots; then the budgets (:func:`bisect`, in this process). Returns {"run": cases run,
    "skipped": cases found, "failed": {case: error}, "budgets": [...], "wall_time": s}."""
    started = wallclock.perf_counter()
    out = Path(out)
    (out / "cases").mkdir(parents=True, exist_ok=True)
    store = _Store(campaign, out)
    results, ran = store.run(campaign.cases, workers, scheduler, in_process, progress)
    if campaign.cases:
        write_table(out, campaign, [results[case.name] for case in campaign.cases])
    budgets = [bisect(campaign, budget, store) for budget in campaign.budgets]
    if budgets:
        write_budgets(out, budgets)
    failed = {name: r["error"] for name, r in results.items() if r["error"] is not None}
    return {"run": ran, "skipped": len(campaign.cases) - ran, "failed": failed, "budgets": budgets,
            "wall_time": wallclock.perf_counter() - started}


class _Store:
    """The cases of a campaign in ``out/cases``: each run once per definition."""

    def __init__(self, campaign: CampaignFile, out: Path):
        self.campaign, self.out = campaign, out
        self.code, self.seeds = code_digest(), run_seeds(campaign.seed, campaign.draws)

    def run(self, cases, workers: int = 2, scheduler: str | None = None, in_process: bool = True,
            progress: bool = False) -> tuple[dict[str, dict], int]:
        """The results of ``cases`` by name (stored ones read, the others run and stored),
        and how many were run."""
        plan = []                    # (case, definition, path, stored result or None)
        for case in cases:
            wanted = definition(self.campaign, case, self.code)
            path = self.out / "cases" / f"{case.slug}-{definition_key(wanted)}.json"
            plan.append((case, wanted, path, _stored(path, wanted)))
        pending = [(case, wanted, path) for case, wanted, path, stored in plan if stored is None]
        results = {case.name: stored for case, _, _, stored in plan if stored is not None}

        def keep(case: Case, wanted: dict, path: Path, result: dict) -> None:
            stored = {"definition": wanted, **result}
            text = json.dumps(stored, indent=1) + "\n"
            atomic_write(path, lambda stream: stream.write(text))
            results[case.name] = stored

        payloads = [(case.scenario(self.campaign.scenario), self.seeds, self.campaign.segments)
                    for case, _, _ in pending]
        if in_process:
            for (case, wanted, path), payload in _bar(list(zip(pending, payloads)), progress):
                keep(case, wanted, path, _task(payload))
        elif pending:
            _on_dask(pending, payloads, keep, workers, scheduler, progress)
        return results, len(pending)


def _passes(result: dict, judged: tuple[str, ...] | None = None) -> tuple[bool, str | None]:
    """Whether a case met every measured requirement (of ``judged``, None: all) in every
    draw, and the first it missed."""
    if result["error"] is not None:
        return False, result["error"]
    for row in result["rows"]:
        for key, value in row.items():
            name = key[len("requirement."):-len(".passed")]
            if key.startswith("requirement.") and key.endswith(".passed") and value is False and (
                    judged is None or name in judged):
                return False, name
    return True, None


def bisect(campaign: CampaignFile, budget: Budget, store: _Store) -> dict:
    """The largest value of ``budget``'s parameters that meets every requirement judged
    (``budget.requirements``, default all) in every draw: both ends checked (low must pass, high must fail), then ``steps`` halvings of the
    interval, assuming the requirements pass below a threshold and fail above it. Returns
    {"parameter", "passes" (the largest value passing), "fails" (the smallest failing),
    "missed" (the requirement missed there), "evaluations"}."""
    where = f"{campaign.path}: [[budget]] {budget.parameters[0]}"

    def verdict(value: float) -> tuple[bool, str | None]:
        case = budget.case(campaign.scenario, value, campaign.path, where)
        results, _ = store.run([case])
        return _passes(results[case.name], budget.requirements)

    evaluations = 2
    low_ok, low_missed = verdict(budget.low)
    high_ok, high_missed = verdict(budget.high)
    outcome = {"parameter": budget.parameters[0], "low": budget.low, "high": budget.high}
    if not low_ok:
        return {**outcome, "passes": None, "fails": budget.low, "missed": low_missed, "evaluations": evaluations,
                "note": "low already misses a requirement"}
    if high_ok:
        return {**outcome, "passes": budget.high, "fails": None, "missed": None, "evaluations": evaluations,
                "note": "high still meets every requirement"}
    passes, fails, missed = budget.low, budget.high, high_missed
    for _ in range(budget.steps):
        middle = budget.middle(passes, fails)
        ok, why = verdict(middle)
        evaluations += 1
        if ok:
            passes = middle
        else:
            fails, missed = middle, why
    return {**outcome, "passes": passes, "fails": fails, "missed": missed, "evaluations": evaluations, "note": ""}


def write_budgets(out: Path, budgets: list[dict]) -> None:
    """``budget.csv``: the allowable error budget, a row per [[budget]]."""
    columns = ["parameter", "low", "high", "passes", "fails", "missed", "evaluations", "note"]
    atomic_write(out / "budget.csv", lambda stream: _write_csv(stream, columns, budgets))


def _bar(items, progress: bool, total: int | None = None):
    """``items`` with a progress bar of cases done and time left on stderr (tqdm) if asked."""
    if not progress:
        return items
    from tqdm import tqdm
    return tqdm(items, total=total if total is not None else len(items), unit="case", file=sys.stderr)


def _on_dask(pending, payloads, keep, workers: int, scheduler: str | None, progress: bool) -> None:
    from dask.distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        futures = {client.submit(_task, payload, pure=False, retries=3): item
                   for item, payload in zip(pending, payloads)}
        for future in _bar(as_completed(futures), progress, total=len(futures)):
            case, wanted, path = futures[future]
            keep(case, wanted, path, future.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def table_columns(campaign: CampaignFile, results: list[dict]) -> list[str]:
    """case, the swept parameters, draw, seed, then every figure in first-seen order."""
    figures: dict[str, None] = {}
    for result in results:
        for row in result["rows"] or []:
            figures.update(dict.fromkeys(k for k in row if k != "seed"))
    return ["case", *campaign.swept, "draw", "seed", *figures]


def write_table(out: Path, campaign: CampaignFile, results: list[dict]) -> None:
    """``table.csv`` and ``table.parquet`` (a row per case and draw; a failed case one row
    with its error), and the plots."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = table_columns(campaign, results)
    rows = []
    for case, result in zip(campaign.cases, results):
        swept = {f"{c}.{p}" if c else p: v for c, p, v in case.overrides}
        for draw, figures in enumerate(result["rows"] or [{}]):
            row = {"case": case.name, **{n: swept.get(n) for n in campaign.swept}, "draw": draw, **figures}
            if result["error"] is not None:
                row["error"] = result["error"]
            rows.append(row)
    if any("error" in row for row in rows):
        columns.append("error")
    table = pa.table({c: [row.get(c) for row in rows] for c in columns})
    atomic_write(out / "table.parquet", lambda stream: pq.write_table(table, stream), binary=True)
    atomic_write(out / "table.csv", lambda stream: _write_csv(stream, columns, rows))
    _plots(out, campaign, rows)


def _write_csv(stream, columns: list[str], rows: list[dict]) -> None:
    """``rows`` (dicts) under ``columns``, by the csv module (a missing value empty, floats as
    ``repr``, which reads back bit for bit)."""
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([["" if row.get(c) is None else row.get(c) for c in columns] for row in rows])


def _plots(out: Path, campaign: CampaignFile, rows: list[dict]) -> None:
    """Each plotted figure against each swept parameter of a one-parameter sweep: the median
    of the draws and their range."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (out / "plots").mkdir(exist_ok=True)
    for parameter in campaign.swept:
        points = [r for r in rows if r.get(parameter) is not None and "error" not in r]
        values = sorted({r[parameter] for r in points if isinstance(r[parameter], (int, float))})
        if len(values) < 2:
            continue
        for figure in FIGURES_PLOTTED:
            series = [[r[figure] for r in points if r[parameter] == v and r.get(figure) is not None] for v in values]
            if not all(series):
                continue
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.plot(values, [np.median(s) for s in series], "o-", label="median of the draws")
            ax.fill_between(values, [min(s) for s in series], [max(s) for s in series], alpha=0.3,
                            label=f"range of {len(series[0])} draws")
            ax.set_xlabel(parameter)
            ax.set_ylabel(figure)
            if all(v > 0 for v in values) and max(values) / min(values) > 50:
                ax.set_xscale("log")
            ax.legend()
            ax.grid(True, alpha=0.3)
            fig.tight_layout()
            fig.savefig(out / "plots" / f"{parameter}__{figure.replace(' ', '_')}.png", dpi=100)
            plt.close(fig)


def failed_message(summary: dict) -> str:
    """One line per failed case."""
    return "\n".join(f"  {name}: {error}" for name, error in summary["failed"].items())

