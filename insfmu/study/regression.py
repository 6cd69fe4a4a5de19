"""Regression references: short windows of the scenarios, re-run and compared in CI.

``scenarios/reference/cases.json`` lists the cases: a scenario, a stop time, and
tolerances per variable pattern (``fnmatch`` on ``Component.variable``; the first match
wins) as ``[absolute, relative]``. Each case's reference is
``scenarios/reference/<case>.csv`` (the ``result.csv`` layout). A difference passes where
|x − x_ref| ≤ absolute + relative·|x_ref|.

``insfmu regress`` re-runs the cases and reports the first difference of each failing
variable (scenario, variable, time, size); ``insfmu regress --update`` rewrites the
references deliberately and prints what changed.

The references are the project's own earlier output: they catch unintended change, they
are not a check of the physics (the physics tests compare with independent results).

Across machines: a reference is compared to a tolerance, never bit for bit. Another CPU
may give other last bits of transcendental functions (numpy dispatches them to SIMD
variants by CPU, glibc's libm to FMA variants, OpenBLAS its kernels), an ulp-level
difference inside the chain; the tolerances (``1e-9 + 1e-9·|x|``, the truth's
``1e-9 + 1e-12·|x|``, event counters exact) are some 30 times the change that 4 ulp of one
input make over each window (``tests/test_regression.py``), while a change of the model
(a shock 0.1 m/s larger) shows at once. Integer outputs (fix and update counters) depend
only on the tick grid, which is integer arithmetic.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import json
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from insfmu.cosim import ssp
from insfmu.cosim.master import SimulationError, run
from insfmu.cosim.outfolder import FAILURE, INCOMPLETE, OutputError, OutputFolder, check_outcome
from insfmu.cosim.results import read_csv, write_csv

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "scenarios" / "reference"


@dataclass(frozen=True)
class Case:
    name: str
    scenario: Path
    stop_time: Fraction
    tolerances: tuple[tuple[str, float, float], ...]  # (pattern, absolute, relative)

    def tolerance(self, column: str) -> tuple[float, float]:
        for pattern, absolute, relative in self.tolerances:
            if fnmatch.fnmatchcase(column, pattern):
                return absolute, relative
        return 0.0, 0.0


def cases(folder: Path = REFERENCE) -> list[Case]:
    spec = json.loads((folder / "cases.json").read_text())
    return [Case(c["name"], (ROOT / c["scenario"]).resolve(), Fraction(str(c["stop_time"])),
                 tuple((p, float(a), float(r)) for p, (a, r) in c["tolerances"].items())) for c in spec["cases"]]


def simulate(case: Case, fmus: Path | None = None, overrides: dict | None = None):
    """Run ``case`` (its FMUs taken from ``fmus`` if given, else the scenario's sources;
    ``overrides``: ``{component: {parameter: value}}``)."""
    scenario = ssp.load(case.scenario, fmus=fmus).with_parameters(overrides or {})
    try:
        return run(dataclasses.replace(scenario, stop_time=case.stop_time))
    except SimulationError as error:
        raise SimulationError(f"regression case {case.name}: {error}", error.partial) from None


def compare(case: Case, columns: list[str], table: np.ndarray, reference: Path) -> list[str]:
    """One message per variable that differs from the reference beyond its tolerance."""
    ref_columns, ref_table = read_csv(reference)
    problems = []
    if columns != ref_columns or table.shape != ref_table.shape:
        missing = sorted(set(ref_columns) - set(columns))
        extra = sorted(set(columns) - set(ref_columns))
        return [f"{case.name}: the recorded table changed shape {ref_table.shape} -> {table.shape}; "
                f"columns missing {missing[:5]}, new {extra[:5]}"]
    time = table[:, 0]
    for k, column in enumerate(columns[1:], start=1):
        absolute, relative = case.tolerance(column)
        difference = np.abs(table[:, k] - ref_table[:, k])
        bad = np.flatnonzero(difference > absolute + relative * np.abs(ref_table[:, k]))
        if len(bad):
            first = bad[0]
            problems.append(f"{case.name} ({case.scenario.relative_to(ROOT)}): {column} differs from the reference "
                            f"from t = {time[first]:g} s by {difference[first]:.3g} (max {difference.max():.3g} at "
                            f"t = {time[np.argmax(difference)]:g} s; tolerance {absolute:g} + {relative:g}·|x|)")
    return problems


class RegressionError(ValueError):
    """A reference folder that cannot be compared with: the message says why."""


def check_references(folder: Path = REFERENCE) -> None:
    """Refuse a reference folder that is not one whole set: a failed or unfinished
    ``--update`` (:func:`insfmu.cosim.outfolder.check_outcome`), a case without its reference or
    a reference without its case."""
    try:
        check_outcome(folder, "reference")
    except OutputError as error:
        raise RegressionError(str(error)) from None
    names = {case.name for case in cases(folder)}
    found = {path.stem for path in Path(folder).glob("*.csv")}
    if names != found:
        raise RegressionError(f"{folder}: the references do not match cases.json: cases without a reference "
                             f"{sorted(names - found)}, references without a case {sorted(found - names)}; "
                             f"write them with insfmu regress --update")


def check(fmus: Path | None = None, folder: Path = REFERENCE) -> list[str]:
    """Re-run every case; the messages of what differs (empty: all as referenced)."""
    check_references(folder)
    problems = []
    for case in cases(folder):
        result = simulate(case, fmus)
        table = np.column_stack([result.time, result.values])
        problems += compare(case, ["time", *result.columns], table, folder / f"{case.name}.csv")
    return problems


def update(fmus: Path | None = None, folder: Path = REFERENCE) -> list[str]:
    """Rewrite every reference; returns what changed, per case. Every case is run before
    any reference is written, so a failing case leaves all of them as they were; the
    writing holds the folder (:class:`insfmu.cosim.outfolder.OutputFolder`), so that a failure
    there marks it failed."""
    results = {case.name: simulate(case, fmus) for case in cases(folder)}
    changes = []
    for case in cases(folder):
        result, path = results[case.name], folder / f"{case.name}.csv"
        if path.exists():
            table = np.column_stack([result.time, result.values])
            found = compare(case, ["time", *result.columns], table, path)
            changes += found or [f"{case.name}: unchanged within its tolerances"]
        else:
            changes.append(f"{case.name}: new reference")
    with OutputFolder(folder, "insfmu regress --update", clear=(".*.tmp", FAILURE, INCOMPLETE)) as claimed:
        for name, result in results.items():
            write_csv(folder / f"{name}.csv", result)
        claimed.done()
    return changes
