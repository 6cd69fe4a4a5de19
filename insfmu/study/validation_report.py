"""The validation against the source: its §7 set and its §8 sensitivity study (and §6.3, §6.4,
§5.3) beside ours, every verdict computed.

Reads the tables of the campaigns in ``scenarios/campaigns`` — ``validation.toml`` and
``validation_replay.toml`` (the §7 set), ``source8.toml`` (§8, §6.4), ``vertical_channel.toml``
(§6.3), ``gravity_model.toml`` (§5.3) and ``sensor_selection.toml`` (DESIGN §7 per ISA
preset) — from their output folders (``table.csv``: a row per case and draw),
``error_budget.toml``'s ``budget.csv`` (the allowable error budget), and the source's values
(``scenarios/campaigns/source8_values.toml``, cited by table and figure), and writes one
report, ``validation.md`` and ``validation.json``: for every
table and figure, our value, the source's, their ratio, a trend verdict and an explanation,
each generated from the numbers (no number is typed into a sentence), and the figure of each
sweep against the swept value with the source's points beside ours and the spread of the draws
as a band (``*.png``)::

    python -m insfmu.study.validation_report [--campaigns DIR] [--out DIR] [--update]

(``--campaigns`` default ``results/campaigns``, ``--out`` default ``results/validation``; the
reports kept are in ``docs/validation/``). A campaign whose folder is missing is left out;
with ``--update`` the report already in ``--out`` keeps the findings of the campaigns not
found (:func:`read_report`), those found replacing theirs (:func:`updated`), so one campaign
rerun renews its part of the report alone.

"Ours" is the median of a case's draws, its band the smallest and largest draw. Two
magnitudes agree within ``factor`` of the values file; a change from the default case is
significant above ``significant_ratio`` (either way) and negligible within it.

Three explanations need a computation of their own, each independent of the navigation code
(the truth profile of :mod:`trajectory_fmu.aldebaran` and the gravity of :mod:`insfmu.physics.earth`):

* :func:`zonal_velocity_error`: J2 instead of J4 in the algorithm, −∫ (g_J4 − g_J2)(r(t)) dt
  along the truth, the J3 and J4 terms apart, in the RSW frame at the end;
* :func:`altitude_error_growth`: an initial position error propagated by the gravity gradient
  along the truth, δr̈ = ∂g/∂r (r(t)) δr, beside the source's Eq. 63 δh0 cosh(√(2g/r) t);
* :func:`accelerometer_floor`: the largest position error the Quasar 3000's accelerometer
  terms give before the first fix, s ∫₀ᵀ (T − t) ‖f(t)‖ dt + √3 b T²/2 (scale-factor
  uncertainty s, bias uncertainty b per axis).

Public: :func:`build`, :func:`markdown`, :func:`write`, :func:`load_values`, :func:`read_table`,
:func:`agrees`, :func:`same_trend`, :func:`grows`, :func:`change`, :class:`Finding`,
:func:`zonal_velocity_error`, :func:`altitude_error_growth`, :func:`accelerometer_floor`,
:func:`read_report`, :func:`updated`.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imu_fmu.presets import DEFAULT_PRESET
from insfmu.cosim.atomic import atomic_write

ROOT = Path(__file__).resolve().parent.parent.parent
VALUES = ROOT / "scenarios" / "campaigns" / "source8_values.toml"
BEFORE_FIX, BEFORE_VU, CRUISE, WHOLE = ("release to first fix", "release to first velocity update",
                                        "390–3345 s", "whole run")
UG = 1e-6 * 9.80665            # m/s² per µg (the datasheets' g0)
DEG_H = math.pi / 180 / 3600   # rad/s per °/h


# -- verdicts: generated from numbers ---------------------------------------------------------
def agrees(ours: float | None, theirs: float | None, factor: float) -> bool | None:
    """Whether ``ours`` is within ``factor`` of ``theirs`` (None: either missing or not positive)."""
    if ours is None or theirs is None or not (ours > 0 and theirs > 0):
        return None
    return bool(1 / factor <= ours / theirs <= factor)


def same_trend(ours: list[float], theirs: list[float]) -> bool | None:
    """Whether each step of ``ours`` goes the way the same step of ``theirs`` goes (up or down)."""
    pairs = [(a, b) for a, b in zip(ours, theirs) if a is not None and b is not None]
    if len(pairs) < 2:
        return None
    return all(np.sign(o1 - o0) == np.sign(t1 - t0) for (o0, t0), (o1, t1) in zip(pairs, pairs[1:]))


def grows(values: list[float]) -> bool | None:
    """Whether ``values`` increase at every step (None: fewer than two)."""
    known = [v for v in values if v is not None]
    if len(known) < 2:
        return None
    return all(b > a for a, b in zip(known, known[1:]))


def change(ratio: float, significant: float) -> str:
    """"raises" / "lowers" a figure by more than ``significant`` times, else "negligible"."""
    if ratio > significant:
        return "raises"
    if ratio < 1 / significant:
        return "lowers"
    return "negligible"


def _ratio_text(ours: float, reference: float) -> str:
    return f"{ours / reference:.3g}×" if reference else "—"


# -- data -----------------------------------------------------------------------------------
#: the source's tables: their columns, one value per row
TABLE_COLUMNS = {"table11": ("initial_velocity_error_m_s", "position_m", "velocity_m_s"),
                 "table12": ("initial_attitude_error_rad", "before_position_corrections_m",
                             "before_velocity_corrections_m", "from_390_to_3345_s_m"),
                 "table13": ("initial_attitude_error_rad", "before_velocity_corrections_m_s", "from_390_to_3345_s_m_s")}


def load_values(path: Path = VALUES) -> dict:
    """The source's values (TOML); each table of :data:`TABLE_COLUMNS` with its columns, of one length."""
    values = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    for name, columns in TABLE_COLUMNS.items():
        lengths = {c: len(values.get(name, {}).get(c, [])) for c in columns}
        if len(set(lengths.values())) != 1 or not lengths[columns[0]]:
            raise ValueError(f"{path}: [{name}]: give the columns {list(columns)}, one value per row each "
                             f"(lengths {lengths})")
    return values


def _number(text: str):
    if text in ("", None):
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


@dataclass
class Table:
    """A campaign's table: rows per case and draw, numbers parsed."""

    rows: list[dict]

    def family(self, label: str) -> dict[float, list[dict]]:
        """The draws of each case of the sweep ``label``, by swept value (the case names
        ``label=value``), in the table's order."""
        found: dict = {}
        for row in self.rows:
            name, _, value = row["case"].rpartition("=")
            if name == label:
                found.setdefault(_number(value), []).append(row)
        return found

    def base(self) -> list[dict]:
        return [row for row in self.rows if row["case"] == "base"]

    def with_base(self, label: str, base_value: float) -> dict[float, list[dict]]:
        """The sweep ``label`` with the base case at ``base_value``, sorted by value."""
        return dict(sorted({base_value: self.base(), **self.family(label)}.items()))


def read_table(folder: Path) -> Table:
    """``folder/table.csv`` of :func:`insfmu.study.campaign_cluster.write_table`."""
    path = Path(folder) / "table.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no campaign table; run insfmu campaign on its file first")
    with open(path, newline="") as stream:
        rows = [{k: (v if k == "case" else _number(v)) for k, v in row.items()} for row in csv.DictReader(stream)]
    failed = [row["case"] for row in rows if row.get("error")]
    if failed:
        raise ValueError(f"{path}: the case {failed[0]!r} failed ({rows[0].get('error')}); rerun the campaign")
    return Table(rows)


def spread(draws: list[dict], key: str) -> tuple[float, float, float]:
    """(median, smallest, largest) of ``key`` over a case's draws."""
    values = np.array([row[key] for row in draws], float)
    return float(np.median(values)), float(values.min()), float(values.max())


# -- findings -------------------------------------------------------------------------------
@dataclass
class Series:
    """One curve of a sweep's plot: ours (median, band) or the source's points."""

    label: str
    x: list[float]
    y: list[float]
    low: list[float] | None = None
    high: list[float] | None = None


@dataclass
class Finding:
    name: str
    cite: str
    source: str                          #: the source's result, its numbers or its words
    rows: list[dict]
    trend: bool | None                   #: our trend is the source's
    magnitude: bool | None               #: our magnitudes within the factor (None: no numbers)
    explanation: str
    plots: list[dict] = field(default_factory=list)   #: {"file", "x", "y", "series": [Series], "log_x"}


def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _sweep_plot(file: str, x: str, y: str, ours: dict, key: str, source: Series | None = None,
                log_x: bool = False) -> dict:
    values = list(ours)
    stats = [spread(ours[v], key) for v in values]
    series = [Series("ours: median of the draws, band: their range", values, [s[0] for s in stats],
                     [s[1] for s in stats], [s[2] for s in stats])]
    return {"file": file, "x": x, "y": y, "series": series + ([source] if source else []), "log_x": log_x}


def table11(table: Table, values: dict, isa: dict) -> Finding:
    """§8.1.1, Table 11: the initial velocity error on ECI x."""
    src, factor = values["table11"], values["factor"]
    ours = table.with_base("8.1.1 initial velocity error", 0.0)
    rows = []
    for dv0, p_src, v_src in zip(src["initial_velocity_error_m_s"], src["position_m"], src["velocity_m_s"]):
        p, v = spread(ours[dv0], f"{BEFORE_FIX}.position")[0], spread(ours[dv0], f"{BEFORE_VU}.velocity")[0]
        rows.append({"δv0 [m/s]": dv0, "max ‖δr‖ before 1st fix [m]": p, "source [m]": p_src,
                     "ratio r": p / p_src, "max ‖δv‖ before 1st velocity update [m/s]": v, "source [m/s]": v_src,
                     "ratio v": v / v_src, "agree": agrees(p, p_src, factor) and agrees(v, v_src, factor)})
    x = np.array(src["initial_velocity_error_m_s"])
    ours_slope = np.polyfit(x, [r["max ‖δr‖ before 1st fix [m]"] for r in rows], 1)[0]
    src_slope = np.polyfit(x, src["position_m"], 1)[0]
    first_fix = float(np.median([row[f"{BEFORE_FIX}.end"] for row in table.base()]))
    explanation = (
        f"The position maxima grow as δv0 × {ours_slope:.3g} s (least squares over the rows), the source's as "
        f"δv0 × {src_slope:.3g} s: an initial velocity error integrates into position until the first fix, ours at "
        f"{first_fix:g} s (the 35 s GNSS gap); the source's slope says its first position correction came "
        f"{src_slope - first_fix:.3g} s later than ours. The velocity maxima are δv0 plus the zero-error floor "
        f"(ours {rows[0]['max ‖δv‖ before 1st velocity update [m/s]']:.3g} m/s, the source's {rows[0]['source [m/s]']:g}).")
    trend = same_trend([r["max ‖δr‖ before 1st fix [m]"] for r in rows], src["position_m"])
    magnitude = all(r["agree"] for r in rows[1:])
    plots = [_sweep_plot("table11_position.png", "initial velocity error [m/s]", "max ‖δr‖ before the first fix [m]",
                         ours, f"{BEFORE_FIX}.position", Series("source, Table 11", list(x), src["position_m"])),
             _sweep_plot("table11_velocity.png", "initial velocity error [m/s]",
                         "max ‖δv‖ before the first velocity update [m/s]", ours, f"{BEFORE_VU}.velocity",
                         Series("source, Table 11", list(x), src["velocity_m_s"]))]
    return Finding("initial velocity error", src["cite"], src["text"], rows, trend, magnitude, explanation, plots)


def _burn_start(trajectory: dict) -> float:
    """When the circularisation burns on the truth profile: at the apogee passage [s]."""
    profile, _ = _profile(trajectory)
    return float(profile.orbit.t_apogee[0])


def tables12_13(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    """§8.1.2, Tables 12 and 13: the initial attitude error, the value about each body axis."""
    t12, t13, factor = values["table12"], values["table13"], values["factor"]
    ours = table.with_base("8.1.2 initial attitude error", 0.0)
    columns = [("r before 1st fix [m]", f"{BEFORE_FIX}.position", t12["before_position_corrections_m"]),
               ("r before 1st velocity update [m]", f"{BEFORE_VU}.position", t12["before_velocity_corrections_m"]),
               ("r 390–3345 s [m]", f"{CRUISE}.position", t12["from_390_to_3345_s_m"]),
               ("v before 1st velocity update [m/s]", f"{BEFORE_VU}.velocity", t13["before_velocity_corrections_m_s"]),
               ("v 390–3345 s [m/s]", f"{CRUISE}.velocity", t13["from_390_to_3345_s_m_s"])]
    rows = []
    x = t12["initial_attitude_error_rad"]
    for k, angle in enumerate(x):
        row = {"δθ0 per axis [rad]": angle}
        for name, key, src in columns:
            mine = spread(ours[angle], key)[0]
            row[name], row[f"source {name}"], row[f"ratio {name}"] = mine, src[k], mine / src[k]
        rows.append(row)
    per_column = []
    for name, _, src in columns:
        mine = [r[name] for r in rows]
        slope_ratio = np.polyfit(x, mine, 1)[0] / np.polyfit(x, src, 1)[0]
        per_column.append((name, same_trend(mine, src), all(agrees(m, s, factor) for m, s in zip(mine[1:], src[1:])),
                           slope_ratio))
    text = "; ".join(f"{name}: trend {_fmt(t)}, within ×{factor:g} {_fmt(m)}, slope ratio {s:.3g}"
                     for name, t, m, s in per_column)
    early = [s for name, _, _, s in per_column[:2]]
    explanation = (
        f"Per column: {text}. Our error is the value about each of the three body axes, a rotation of "
        f"√3 = {math.sqrt(3):.3g} times the value; the early columns' slope ratio ({min(early):.3g}–{max(early):.3g}) "
        f"is {'near' if abs(np.mean(early) / math.sqrt(3) - 1) < 0.3 else 'not near'} √3, so the source's error was "
        f"{'most likely about one axis (like its Table 11 velocity error on one ECI axis)' if abs(np.mean(early) / math.sqrt(3) - 1) < 0.3 else 'not simply one axis against our three'}. "
        f"Zero row: ours {rows[0]['r before 1st fix [m]']:.3g} m before the first fix, the source's "
        f"{rows[0]['source r before 1st fix [m]']:g} m (see the accelerometer floor). "
        + _coast_note(_burn_start(trajectory), spread(table.base(), f"{CRUISE}.end")[0]))
    trend = all(t for _, t, _, _ in per_column if t is not None)
    magnitude = all(m for _, _, m, _ in per_column[:2] + per_column[3:4])
    plots = [_sweep_plot(f"tables12_13_{k}.png", "initial attitude error per axis [rad]", name, ours, key,
                         Series("source, Tables 12/13", list(x), src), log_x=False)
             for k, (name, key, src) in enumerate(columns)]
    return Finding("initial attitude error", f"{t12['cite']}; {t13['cite']}", t12["text"], rows, trend, magnitude,
                   explanation, plots)


def _coast_note(burn: float, end: float) -> str:
    """Whether the 390–3345 s window (ending at ``end``) holds the circularisation burn."""
    if end <= burn:
        return (f"The window 390–{end:g} s ends before the circularisation burn ({burn:.1f} s): the coast alone, "
                f"as the source's intermediate orbit.")
    return (f"Our 390–{end:g} s window holds the circularisation burn, which starts at the apogee passage "
            f"({burn:.1f} s) on our profile, after 3345 s on the source's: thrust under an uncorrected attitude "
            f"error; source8_coast.toml gives the coast alone.")


def tables12_13_coast(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    """Tables 12 and 13's 390–3345 s columns on the coast alone (the window stopped before the burn)."""
    t12, t13, factor = values["table12"], values["table13"], values["factor"]
    ours = table.with_base("8.1.2 initial attitude error", 0.0)
    x = t12["initial_attitude_error_rad"]
    rows = []
    for k, angle in enumerate(x):
        r, v = spread(ours[angle], f"{CRUISE}.position")[0], spread(ours[angle], f"{CRUISE}.velocity")[0]
        rows.append({"δθ0 per axis [rad]": angle, "r coast [m]": r, "source r [m]": t12["from_390_to_3345_s_m"][k],
                     "ratio r": r / t12["from_390_to_3345_s_m"][k], "v coast [m/s]": v,
                     "source v [m/s]": t13["from_390_to_3345_s_m_s"][k], "ratio v": v / t13["from_390_to_3345_s_m_s"][k]})
    trend = bool(same_trend([r["r coast [m]"] for r in rows], t12["from_390_to_3345_s_m"]) and
                 same_trend([r["v coast [m/s]"] for r in rows], t13["from_390_to_3345_s_m_s"]))
    magnitude = all(agrees(r["r coast [m]"], r["source r [m]"], factor) and agrees(r["v coast [m/s]"], r["source v [m/s]"], factor)
                    for r in rows)
    ratios = [r["ratio r"] for r in rows] + [r["ratio v"] for r in rows]
    explanation = (_coast_note(_burn_start(trajectory), spread(table.base(), f"{CRUISE}.end")[0])
                   + f" Ours over the source's: {min(ratios):.3g}–{max(ratios):.3g}. Our zero row, "
                   f"{rows[0]['r coast [m]']:.3g} m and {rows[0]['v coast [m/s]']:.3g} m/s, is "
                   f"{rows[0]['ratio r']:.3g}× and {rows[0]['ratio v']:.3g}× the source's: a floor of the Quasar 3000's "
                   f"errors between fixes that the source's 1 mm does not have; above it ours grows by "
                   f"{rows[-1]['r coast [m]'] - rows[0]['r coast [m]']:.3g} m up to {x[-1]:g} rad, the source's by "
                   f"{t12['from_390_to_3345_s_m'][-1] - t12['from_390_to_3345_s_m'][0]:.3g} m.")
    plots = [_sweep_plot("tables12_13_coast_position.png", "initial attitude error per axis [rad]",
                         "max ‖δr‖ on the coast [m]", ours, f"{CRUISE}.position",
                         Series("source, Table 12 (390–3345 s)", list(x), t12["from_390_to_3345_s_m"])),
             _sweep_plot("tables12_13_coast_velocity.png", "initial attitude error per axis [rad]",
                         "max ‖δv‖ on the coast [m/s]", ours, f"{CRUISE}.velocity",
                         Series("source, Table 13 (390–3345 s)", list(x), t13["from_390_to_3345_s_m_s"]))]
    return Finding("initial attitude error on the coast", f"{t12['cite']}; {t13['cite']}: 390–3345 s columns",
                   "the intermediate orbit's maxima grow with the initial attitude error", rows, trend, magnitude,
                   explanation, plots)


def _relative(table: Table, label: str, base_value: float, keys: list[tuple[str, str]],
              scale: float = 1.0) -> tuple[dict, list[dict]]:
    """The sweep with the base at ``base_value`` and rows of each case's medians of
    ``keys`` [(column, figure)] and their ratio to the base's; values shown × ``scale``."""
    ours = table.with_base(label, base_value)
    base = {key: spread(table.base(), key)[0] for _, key in keys}
    rows = []
    for value, draws in ours.items():
        row = {"value": value * scale, "default": value == base_value}
        for column, key in keys:
            median, low, high = spread(draws, key)
            row[column], row[f"{column} draws"] = median, f"{low:.3g}–{high:.3g}"
            row[f"{column} / default"] = median / base[key]
        rows.append(row)
    return ours, rows


def _statement(rows: list[dict], column: str, levels: list[float], expected: str, significant: float) -> bool:
    """Whether every row at ``levels`` changes ``column`` as ``expected`` ("negligible" or
    "raises") from the default."""
    chosen = [r for r in rows if any(math.isclose(r["value"], level, rel_tol=1e-9) for level in levels)]
    return bool(chosen) and all(change(r[f"{column} / default"], significant) == expected for r in chosen)


def _joined(values: list[float], unit: str) -> str:
    return ", ".join(f"{v:.3g}{unit}" for v in values)


def _changes(rows: list[dict], column: str, significant: float, unit: str) -> str:
    return ", ".join(f"{r['value']:.3g} {unit}: {r[f'{column} / default']:.3g}× ({change(r[f'{column} / default'], significant)})"
                     for r in rows if not r["default"])


EARLY = ("max ‖δr‖ before 1st velocity update [m]", f"{BEFORE_VU}.position")
EARLY_V = ("max ‖δv‖ before 1st velocity update [m/s]", f"{BEFORE_VU}.velocity")
FIRST_FIX = ("max ‖δr‖ before 1st fix [m]", f"{BEFORE_FIX}.position")
CRUISE_R = ("max ‖δr‖ 390–3345 s [m]", f"{CRUISE}.position")
CRUISE_V = ("max ‖δv‖ 390–3345 s [m/s]", f"{CRUISE}.velocity")


def initial_position(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    """§8.1.3, Figure 81: the initial position error (on ECI x, radial at release) through the
    first updates; the velocity error its gravity error makes, 2 g/r δr0 t, set beside the
    default case's own velocity maximum."""
    from insfmu.physics.earth import gravity_i
    src, sig = values["figure81"], values["significant_ratio"]
    ours, rows = _relative(table, "8.1.3 initial position error", 0.0, [FIRST_FIX, EARLY_V, CRUISE_R])
    top = rows[-1]
    profile, order = _profile(trajectory)
    r0 = profile.evaluate(np.array([[0.0]])).r_i[0, 0]
    gradient = 2 * np.linalg.norm(gravity_i(r0, order)) / np.linalg.norm(r0)
    t_fix = float(np.median([row[f"{BEFORE_FIX}.end"] for row in table.base()]))
    gravity_dv = gradient * top["value"] * t_fix
    floor = spread(table.base(), EARLY_V[1])[0]
    lingers = change(top[f"{EARLY_V[0]} / default"], sig) == "raises"
    removed = all(change(r[f"{CRUISE_R[0]} / default"], sig) == "negligible" for r in rows)
    explanation = (
        f"Before the first fix the position error is the initial one ({_joined([r[FIRST_FIX[0]] for r in rows], ' m')} "
        f"for δr0 = {_joined([r['value'] for r in rows], ' m')}). The gravity computed at the wrong position makes "
        f"a velocity error, which the source sees last past the first position update; our maximum velocity error "
        f"before the first velocity update is {_changes(rows, EARLY_V[0], sig, 'm')} the default's (raised at the "
        f"largest level: "
        f"{_fmt(lingers)}): {top['value']:g} m of radial error gives a gravity error of 2g/r δr0 = "
        f"{gradient * top['value']:.3g} m/s², {gravity_dv:.3g} m/s by the first fix ({t_fix:g} s), against the "
        f"default's own {floor:.3g} m/s ({gravity_dv / floor:.2g} of it). From 390 s to 3345 s: "
        f"{_changes(rows, CRUISE_R[0], sig, 'm')} (back to the default at every level: {_fmt(removed)}). The seed "
        f"gives the levels only in Figure 81: ours.")
    return Finding("initial position error", src["cite"], src["text"], rows, lingers and removed, None, explanation,
                   [_sweep_plot("figure81.png", "initial position error on ECI x [m]", EARLY_V[0], ours, EARLY_V[1],
                                log_x=True)])


def accelerometer_random_walk(table: Table, values: dict, isa: dict) -> Finding:
    src, sig = values["figures82_85"], values["significant_ratio"]
    ours, rows = _relative(table, "8.2.1 accelerometer random walk", 0.0, [EARLY, CRUISE_R], UG)
    negligible = _statement(rows, CRUISE_R[0], src["negligible_m_s2"], "negligible", sig)
    significant = _statement(rows, CRUISE_R[0], src["significant_m_s2"], "raises", sig)
    explanation = (f"Ratio to the default (MRWE 0) of the 390–3345 s maximum: {_changes(rows, CRUISE_R[0], sig, 'm/s²')}; "
                   f"before the first velocity update: {_changes(rows, EARLY[0], sig, 'm/s²')}. The source: "
                   f"{src['negligible_m_s2']} m/s² negligible ({_fmt(negligible)} here), {src['significant_m_s2']} "
                   f"m/s² considerable ({_fmt(significant)} here).")
    return Finding("accelerometer random walk", src["cite"], src["text"], rows, negligible and significant, None,
                   explanation, [_sweep_plot("figures82_85.png", "accelerometer MRWE [µg]", CRUISE_R[0], ours,
                                             CRUISE_R[1], log_x=False)])


def gyro_random_walk(table: Table, values: dict, isa: dict) -> Finding:
    src, sig = values["figures86_87"], values["significant_ratio"]
    ours, rows = _relative(table, "8.2.2 gyro random walk", isa["gyro_random_max_deg_h"], [EARLY, CRUISE_R], DEG_H)
    widths = [spread(draws, EARLY[1])[2] - spread(draws, EARLY[1])[1] for draws in ours.values()]
    accel = _relative(table, "8.2.1 accelerometer random walk", 0.0, [EARLY, CRUISE_R], UG)[1]
    top_gyro, top_accel = rows[-1], accel[-1]
    early_more = top_gyro[f"{EARLY[0]} / default"] > top_accel[f"{EARLY[0]} / default"]
    cruise_less = top_gyro[f"{CRUISE_R[0]} / default"] < top_accel[f"{CRUISE_R[0]} / default"]
    explanation = (
        f"Spread of the draws before the first velocity update (largest − smallest): "
        f"{_joined(widths, ' m')} for MRWE {_joined([r['value'] for r in rows], '')} rad/s "
        f"({'grows' if grows(widths) else 'does not grow at every step'} with the MRWE, the source: it grows). "
        f"At the largest levels (gyro {top_gyro['value']:.3g} rad/s, accelerometer {top_accel['value']:.3g} m/s²) the "
        f"early maximum rises {top_gyro[f'{EARLY[0]} / default']:.3g}× against {top_accel[f'{EARLY[0]} / default']:.3g}× "
        f"(gyro more: {_fmt(early_more)}), the 390–3345 s one {top_gyro[f'{CRUISE_R[0]} / default']:.3g}× against "
        f"{top_accel[f'{CRUISE_R[0]} / default']:.3g}× (accelerometer more: {_fmt(cruise_less)}).")
    return Finding("gyro random walk", src["cite"], src["text"], rows, bool(grows(widths)) and early_more and cruise_less,
                   None, explanation, [_sweep_plot("figures86_87.png", "gyro MRWE [°/h]", EARLY[0], ours, EARLY[1],
                                                   log_x=True)])


def accelerometer_bias(table: Table, values: dict, isa: dict) -> Finding:
    src, sig = values["figures88_89"], values["significant_ratio"]
    default = isa["accel_bias_ug_uncertainty"]
    ours, rows = _relative(table, "8.3.1 accelerometer bias error", default, [EARLY, CRUISE_R], UG)
    negligible = _statement(rows, EARLY[0], src["negligible_m_s2"], "negligible", sig)
    significant = _statement(rows, EARLY[0], src["significant_m_s2"], "raises", sig)
    explanation = (
        f"Our default bias error is {default:g} µg = {default * UG:.3g} m/s², above both of the source's levels "
        f"({src['levels_m_s2']} m/s²): as calibration uncertainties they are improvements. Ratio to the default before "
        f"the first velocity update: {_changes(rows, EARLY[0], sig, 'm/s²')}; 390–3345 s: "
        f"{_changes(rows, CRUISE_R[0], sig, 'm/s²')}. The source's 1e-4 negligible: {_fmt(negligible)}; 1e-3 "
        f"significantly worse: {_fmt(significant)} — it cannot be, below the default, unless the source's levels "
        f"were added to the default's error.")
    return Finding("accelerometer bias error", src["cite"], src["text"], rows, negligible and significant, None,
                   explanation, [_sweep_plot("figures88_89.png", "accelerometer bias error [µg]", EARLY[0], ours,
                                             EARLY[1], log_x=True)])


def _growth_finding(table: Table, values: dict, key: str, label: str, default: float,
                    unit: str, name: str, file: str, expect_cruise: bool) -> Finding:
    """A sensor term whose source finding is: the early error grows with it, and (``expect_cruise``)
    the 390–3345 s error too — or (not ``expect_cruise``) it stays negligible there."""
    src, sig = values[key], values["significant_ratio"]
    ours, rows = _relative(table, label, default, [EARLY, CRUISE_R])
    early = grows([r[EARLY[0]] for r in rows])
    cruise = grows([r[CRUISE_R[0]] for r in rows])
    top = rows[-1]
    if expect_cruise:
        trend = bool(early) and bool(cruise)
        said = f"390–3345 s grows at every step: {_fmt(cruise)}"
    else:
        trend = bool(early) and change(top[f"{CRUISE_R[0]} / default"], sig) == "negligible"
        said = f"390–3345 s at the largest level {top[f'{CRUISE_R[0]} / default']:.3g}× the default " \
               f"({change(top[f'{CRUISE_R[0]} / default'], sig)})"
    explanation = (f"Before the first velocity update, ratio to the default: {_changes(rows, EARLY[0], sig, unit)} "
                   f"(grows at every step: {_fmt(early)}); 390–3345 s: {_changes(rows, CRUISE_R[0], sig, unit)}; "
                   f"{said}.")
    return Finding(name, src["cite"], src["text"], rows, trend, None, explanation,
                   [_sweep_plot(file, f"{name} [{unit}]", EARLY[0], ours, EARLY[1], log_x=True),
                    _sweep_plot(file.replace(".png", "_cruise.png"), f"{name} [{unit}]", CRUISE_R[0], ours,
                                CRUISE_R[1], log_x=True)])


def gyro_bias(table: Table, values: dict, isa: dict) -> Finding:
    return _growth_finding(table, values, "figures90_92", "8.3.2 gyro bias error", isa["gyro_bias_deg_h_uncertainty"],
                           "°/h", "gyro bias error", "figures90_92.png", True)


def accelerometer_scale_factor(table: Table, values: dict, isa: dict) -> Finding:
    return _growth_finding(table, values, "figures93_94", "8.4.1 accelerometer scale factor error",
                           isa["accel_scale_factor_ppm_uncertainty"], "ppm",
                           "accelerometer scale-factor error", "figures93_94.png", False)


def gyro_scale_factor(table: Table, values: dict, isa: dict) -> Finding:
    found = _growth_finding(table, values, "figures95_96", "8.4.2 gyro scale factor error",
                            isa["gyro_scale_factor_ppm_uncertainty"], "ppm",
                            "gyro scale-factor error", "figures95_96.png", True)
    bias = _relative(table, "8.3.2 gyro bias error", isa["gyro_bias_deg_h_uncertainty"], [CRUISE_R])[1]
    found.explanation += (f" Beside the gyro bias at the DESIGN §7 limits (0.5 °/h: "
                          f"{next(r[f'{CRUISE_R[0]} / default'] for r in bias if math.isclose(r['value'], 0.5)):.3g}× "
                          f"the default at 390–3345 s; 30 ppm: "
                          f"{next(r[f'{CRUISE_R[0]} / default'] for r in found.rows if math.isclose(r['value'], 30.0)):.3g}×).")
    return found


def ins_rate(table: Table, values: dict, isa: dict) -> Finding:
    src, sig = values["figures97_98"], values["significant_ratio"]
    velocity = EARLY_V
    ours, rows = _relative(table, "8.5 INS rate", src["rate_hz"], [velocity, EARLY])
    lower = [r for r in rows if r["value"] < src["rate_hz"]]
    higher = [r for r in rows if r["value"] > src["rate_hz"]]
    lower_raises = all(change(r[f"{velocity[0]} / default"], sig) == "raises" for r in lower)
    higher_slight = all(r[f"{velocity[0]} / default"] <= 1.0 and change(r[f"{velocity[0]} / default"], sig) == "negligible"
                        for r in higher)
    explanation = (f"Ratio to 200 Hz of the maximum velocity error before the first velocity update: "
                   f"{_changes(rows, velocity[0], sig, 'Hz')}. A lower rate raises it significantly: "
                   f"{_fmt(lower_raises)}; a higher one improves it slightly (ratio ≤ 1, within ×{sig:g}): "
                   f"{_fmt(higher_slight)}."
                   + ("" if lower_raises else " Our figures before the first velocity update are the Quasar 3000's "
                      "sensor errors, not the algorithm's (its own error against the rate is the §7.1.1 finding, ideal "
                      "sensors): the rate does not reach them."))
    return Finding("INS rate", src["cite"], src["text"], rows, lower_raises and higher_slight, None, explanation,
                   [_sweep_plot("figures97_98.png", "INS rate [Hz]", velocity[0], ours, velocity[1], log_x=True)])


def doubled_rate(table: Table, values: dict, isa: dict) -> Finding:
    src, sig = values["figures49_52"], values["significant_ratio"]
    cases = table.with_base("8.5 INS rate", src["rate_hz"])
    rows = []
    for rate in (src["rate_hz"], src["doubled_rate_hz"]):
        final_r = spread(cases[rate], "final.position")[0]
        early = spread(cases[rate], f"{BEFORE_FIX}.position")[0]
        rows.append({"INS rate [Hz]": rate, "final ‖δr‖ [m]": final_r, "final ‖δv‖ [m/s]":
                     spread(cases[rate], "final.velocity")[0], "max ‖δr‖ before 1st fix [m]": early,
                     "final / early maximum": final_r / early})
    ratio = rows[1]["final ‖δr‖ [m]"] / rows[0]["final ‖δr‖ [m]"]
    reduced = change(ratio, sig) == "lowers"
    explanation = (f"Final position error (t = {spread(cases[src['rate_hz']], 'whole run.end')[0]:g} s, after the "
                   f"spin and the 180° turn) at {src['doubled_rate_hz']:g} Hz is {ratio:.3g}× the one at "
                   f"{src['rate_hz']:g} Hz ({change(ratio, sig)}); against the maximum before the first fix it is "
                   f"{rows[0]['final / early maximum']:.3g}× at {src['rate_hz']:g} Hz and "
                   f"{rows[1]['final / early maximum']:.3g}× at {src['doubled_rate_hz']:g} Hz. With fixes every "
                   f"second the position is reset at every fix: what is left at the end is what the INS adds in "
                   f"one fix interval through the spin.")
    return Finding("twice the INS rate through the final spin", src["cite"], src["text"], rows, reduced, None,
                   explanation)


# -- §7, the validation set -------------------------------------------------------------------
IDEAL = "7.1.1 ideal sensors at the INS rate"
ATTITUDE_MAX = ("max attitude error [rad]", None)


def _attitude(draws: list[dict], segment: str = WHOLE) -> float:
    """The median over the draws of the largest of roll, pitch and yaw errors over ``segment``."""
    return float(np.median([max(row[f"{segment}.{a}"] for a in ("roll", "pitch", "yaw")) for row in draws]))


def ideal_rate(table: Table, values: dict, isa: dict) -> Finding:
    """§7.1.1: ideal sensors, free navigation, J4 in the algorithm: E(f) = a/f^b."""
    from nav_fmu.study import fit_power_law
    cases = dict(sorted(table.family(IDEAL).items()))
    f = np.array(list(cases), float)
    rows = [{"INS rate [Hz]": rate, "final ‖δr‖ [m]": spread(d, "final.position")[0],
             "final ‖δv‖ [m/s]": spread(d, "final.velocity")[0]} for rate, d in cases.items()]
    a, b, r2 = fit_power_law(f, [r["final ‖δr‖ [m]"] for r in rows])
    e = {r["INS rate [Hz]"]: r["final ‖δr‖ [m]"] for r in rows}
    knee = None if not {100.0, 200.0, 400.0} <= set(e) else (e[100.0] - e[200.0]) > (e[200.0] - e[400.0]) > 0
    end = spread(next(iter(cases.values())), "whole run.end")[0]
    explanation = (f"Final position error at t = {end:g} s: E = {a:.3g}/f^{b:.3g} m (r² {r2:.3f}; b > 0: "
                   f"{_fmt(b > 0)}). The gain from 100 to 200 Hz is {e.get(100.0, math.nan) - e.get(200.0, math.nan):.3g} m, "
                   f"from 200 to 400 Hz {e.get(200.0, math.nan) - e.get(400.0, math.nan):.3g} m (the first larger: "
                   f"{_fmt(knee)}). The source gives the law's form, not a and b: no magnitude to compare.")
    plot = {"file": "ideal_rate.png", "x": "INS rate [Hz]", "y": "final ‖δr‖ [m]", "log_x": True,
            "series": [Series("ours (ideal sensors)", list(f), [r["final ‖δr‖ [m]"] for r in rows]),
                       Series(f"fit {a:.3g}/f^{b:.3g}", list(f), list(a / f ** b))]}
    return Finding("ideal sensors: E(f) = a/f^b", "§7.1.1, §7.2.1", "E(f) = a/f^b; 200 Hz is a good rate", rows,
                   bool(b > 0) and knee is not False, None, explanation, [plot])


def attitude_functions(table: Table, values: dict, isa: dict) -> Finding:
    """§7.1.2: the error an added body rate adds, ‖δr(case) − δr(reference)‖ at the end (RSW)."""
    reference = table.family(IDEAL)[200.0]

    def final(draws):
        return np.median([[row[f"final.position_{a}"] for a in "RSW"] for row in draws], axis=0)

    rows = []
    for label, when in (("7.1.2 attitude function early about axis", "early"),
                        ("7.1.2 attitude function late about axis", "late")):
        for axis, draws in table.family(label).items():
            rows.append({"law": f"{when}, about body {'xyz'[int(axis) - 1]}", "when": when, "axis": int(axis),
                         "added ‖δr‖ at the end [m]": float(np.linalg.norm(final(draws) - final(reference))),
                         "final ‖δr‖ [m]": spread(draws, "final.position")[0]})
    added = {(r["when"], r["axis"]): r["added ‖δr‖ at the end [m]"] for r in rows}
    orthogonal = [v for (w, k), v in added.items() if w == "early" and k in (2, 3)]
    others = [v for (w, k), v in added.items() if not (w == "early" and k in (2, 3))]
    trend = bool(orthogonal and others) and min(orthogonal) > max(others)
    laws = ", ".join(f"{r['law']} {r['added ‖δr‖ at the end [m]']:.3g} m" for r in rows)
    explanation = (f"Added at the end by each law: {laws}; "
                   f"the early laws orthogonal to body x (the velocity and, nearly, the thrust) add "
                   f"{min(orthogonal):.3g}–{max(orthogonal):.3g} m against at most {max(others):.3g} m for the others "
                   f"(more: {_fmt(trend)}). The reference's own final error is "
                   f"{spread(reference, 'final.position')[0]:.3g} m: the added errors are compared, not the norms.")
    return Finding("sensitivity to attitude functions", "§7.1.2",
                   "high turn rates orthogonal to the acceleration early on give more error than along it or later",
                   [{k: v for k, v in r.items() if k not in ("when", "axis")} for r in rows], trend, None, explanation)


def calibration(table: Table, values: dict, isa: dict) -> Finding:
    """§7.1.3, §7.2.3: scale-factor calibration, gyros against accelerometers."""
    rows = []
    for sensor, label in (("gyro", "7.1.3 gyro scale-factor calibration"),
                          ("accelerometer", "7.1.3 accelerometer scale-factor calibration")):
        for ppm, draws in table.family(label).items():
            rows.append({"sensor": sensor, "uncertainty [ppm]": ppm, "max attitude error [rad]": _attitude(draws),
                         "max ‖δr‖ [m]": spread(draws, f"{WHOLE}.position")[0],
                         "max ‖δr‖ 390–3345 s [m]": spread(draws, f"{CRUISE}.position")[0]})
    top = {r["sensor"]: r for r in rows if r["uncertainty [ppm]"] == max(x["uncertainty [ppm]"] for x in rows)}
    g, a = top["gyro"], top["accelerometer"]
    trend = g["max attitude error [rad]"] > a["max attitude error [rad]"]
    explanation = (f"At {g['uncertainty [ppm]']:g} ppm the gyro gives {g['max attitude error [rad]']:.3g} rad of attitude "
                   f"error, the accelerometer {a['max attitude error [rad]']:.3g} rad "
                   f"({_ratio_text(g['max attitude error [rad]'], a['max attitude error [rad]'])}; gyro more: {_fmt(trend)}); "
                   f"on the position the accelerometer's is {_ratio_text(a['max ‖δr‖ [m]'], g['max ‖δr‖ [m]'])} the gyro's "
                   f"over the whole run and {_ratio_text(a['max ‖δr‖ 390–3345 s [m]'], g['max ‖δr‖ 390–3345 s [m]'])} over "
                   f"390–3345 s, where the GNSS corrects position and velocity but never the attitude.")
    return Finding("calibration: gyro against accelerometer scale factor", "§7.1.3, §7.2.3",
                   "accelerometer parameters matter less than gyro parameters (the attitude is never corrected)",
                   rows, trend, None, explanation)


def _growth_of(table: Table, label: str, default: float, unit: str, name: str, cite: str, values: dict) -> Finding:
    """A family without a figure from the source: how our attitude and position maxima move
    with the value, said from the numbers."""
    sig = values["significant_ratio"]
    cases = table.with_base(label, default)
    rows = [{"value": v, "default": v == default, "max attitude error [rad]": _attitude(d),
             "max ‖δr‖ [m]": spread(d, f"{WHOLE}.position")[0]} for v, d in cases.items()]
    parts = []
    for column in ("max attitude error [rad]", "max ‖δr‖ [m]"):
        series = [r[column] for r in rows]
        ratio = series[-1] / series[0]
        parts.append(f"{column.removeprefix('max ').split(' [')[0]} {series[0]:.3g} → {series[-1]:.3g} "
                     f"({ratio:.3g}×, {change(ratio, sig)}; {'grows at every step' if grows(series) else 'not at every step'})")
    explanation = (f"From {rows[0]['value']:g} to {rows[-1]['value']:g} {unit}: " + "; ".join(parts)
                   + ". The seed ran the test; its result is not in DESIGN §8: ours only.")
    return Finding(name, cite, "no figure", rows, None, None, explanation)


def temperature(table: Table, values: dict, isa: dict) -> Finding:
    return _growth_of(table, "7.1.4 temperature error", isa["temperature_max_error_c"], "°C", "temperature error",
                      "§7.1.4", values)


def random_error(table: Table, values: dict, isa: dict) -> Finding:
    return _growth_of(table, "7.1.5 gyro random error", isa["gyro_random_max_deg_h"], "°/h", "gyro random error",
                      "§7.1.5, §7.2.2", values)


def hybridisation(table: Table, values: dict, isa: dict) -> Finding:
    """§7.3, §6.5: the three update designs."""
    cases = {"position and velocity update from 137 s (default)": table.base(),
             "position update only": table.family("7.3 without velocity update")["position"],
             "modified position update only": table.family("7.3 without velocity update")["modified"],
             "velocity update from the first fix": table.family("7.3 velocity update from")[35.0]}
    rows = [{"design": name, "max ‖δr‖ 390–3345 s [m]": spread(d, f"{CRUISE}.position")[0],
             "max ‖δv‖ 390–3345 s [m/s]": spread(d, f"{CRUISE}.velocity")[0],
             "max ‖δv‖ before 1st velocity update [m/s]": spread(d, f"{BEFORE_VU}.velocity")[0]} for name, d in cases.items()]
    by = {r["design"]: r for r in rows}
    default, position, modified = (by[k] for k in list(cases)[:3])
    over = modified["max ‖δr‖ 390–3345 s [m]"] > position["max ‖δr‖ 390–3345 s [m]"]
    velocity = default["max ‖δv‖ 390–3345 s [m/s]"] < position["max ‖δv‖ 390–3345 s [m/s]"]
    explanation = (f"Over 390–3345 s the modified update's position error is "
                   f"{_ratio_text(modified['max ‖δr‖ 390–3345 s [m]'], position['max ‖δr‖ 390–3345 s [m]'])} the plain "
                   f"update's (over-corrects: {_fmt(over)}); the velocity update takes the velocity error to "
                   f"{_ratio_text(default['max ‖δv‖ 390–3345 s [m/s]'], position['max ‖δv‖ 390–3345 s [m/s]'])} of the "
                   f"position-only design's (better: {_fmt(velocity)}).")
    return Finding("hybridisation designs", "§6.5, §7.3",
                   "the modified position update over-corrects; position and velocity update is the design kept",
                   rows, over and velocity, None, explanation)


def replay(table: Table, values: dict, isa: dict) -> Finding:
    """§7.2: the INS on replayed (recorded) truth."""
    draws = table.base()
    rows = [{"segment": WHOLE, "end [s]": spread(draws, f"{WHOLE}.end")[0],
             "max ‖δr‖ [m]": spread(draws, f"{WHOLE}.position")[0], "max ‖δv‖ [m/s]": spread(draws, f"{WHOLE}.velocity")[0],
             "max attitude error [rad]": _attitude(draws)}]
    explanation = (f"Ideal sensors and free navigation with J4 on our recorded orbit, 0–{rows[0]['end [s]']:g} s: "
                   f"max ‖δr‖ {rows[0]['max ‖δr‖ [m]']:.3g} m, ‖δv‖ {rows[0]['max ‖δv‖ [m/s]']:.3g} m/s, attitude "
                   f"{rows[0]['max attitude error [rad]']:.3g} rad: the algorithm's own error on replayed truth (a spline or "
                   f"time-tag fault would show far above). The seed validated on flight data and gives no figure.")
    return Finding("replay of a recorded orbit (i ≈ 79°)", "§7.2", "validated on 10 Hz recorded flight data; no figure",
                   rows, None, None, explanation)


def gnss_rate(table: Table, values: dict, isa: dict) -> Finding:
    """§8.6, Figures 99-100: the GNSS interval, with the source-like GNSS and with ours."""
    src, sig = values["figures99_100"], values["significant_ratio"]
    grid: dict[tuple[str, float], list[dict]] = {}
    for row in table.rows:
        grid.setdefault((row["Gnss.preset"], row["Gnss.fix_interval"]), []).append(row)
    rows = [{"GNSS": preset, "fix interval [s]": interval, "max ‖δr‖ 390–3345 s [m]": spread(d, CRUISE_R[1])[0],
             "max ‖δv‖ 390–3345 s [m/s]": spread(d, CRUISE_V[1])[0], "max ‖δr‖ before 1st velocity update [m]":
             spread(d, EARLY[1])[0]} for (preset, interval), d in sorted(grid.items())]
    ours = {r["fix interval [s]"]: r for r in rows if r["GNSS"] == "source"}
    e1, e2, e3 = (ours[k]["max ‖δr‖ 390–3345 s [m]"] for k in src["intervals_s"])
    worse = change(e2 / e1, sig) == "raises" and change(e3 / e1, sig) == "raises"
    alike = change(e3 / e2, sig) == "negligible"
    noisy = {r["fix interval [s]"]: r for r in rows if r["GNSS"] != "source"}
    explanation = (f"With the source-like GNSS the 390–3345 s position maximum at {src['intervals_s'][1]:g} s and "
                   f"{src['intervals_s'][2]:g} s is {e2 / e1:.3g}× and {e3 / e1:.3g}× the 1 s one (clearly worse: "
                   f"{_fmt(worse)}), the two {e3 / e2:.3g}× apart (alike: {_fmt(alike)}).")
    if noisy:
        n = [noisy[k]["max ‖δr‖ 390–3345 s [m]"] for k in src["intervals_s"] if k in noisy]
        explanation += (f" With our receiver's errors (our extension) the same maxima are "
                        f"{_joined(n, ' m')}: {n[-1] / n[0]:.3g}× from 1 s to 3 s, the GNSS's own error at every rate.")
    return Finding("GNSS rate", src["cite"], src["text"], rows, worse and alike, None, explanation)


# -- computations independent of the navigation code ---------------------------------------
def _profile(trajectory: dict):
    """The truth profile of the Trajectory parameters ``trajectory`` (over the defaults), and
    the truth's gravity order."""
    from trajectory_fmu.aldebaran import AldebaranProfile
    from trajectory_fmu.trajectory import default_parameters
    parameters = {**default_parameters(), **trajectory}
    return AldebaranProfile(parameters, 1), int(parameters["gravity_order"])


def zonal_velocity_error(t_end: float, trajectory: dict, samples: int = 20001) -> dict[str, np.ndarray]:
    """The velocity error of a J2 algorithm against a J2..J4 truth at ``t_end``, to first order
    (the position error's own gravity left out): δv = −∫₀ᵗ (g_Jn − g_J(n−1))(r(t)) dt per term
    n = 3, 4, each in the truth's RSW frame at ``t_end`` [m/s]."""
    from scipy.integrate import simpson
    from insfmu.physics.earth import gravity_i
    from insfmu.study.analysis import rsw_frame
    profile, _ = _profile(trajectory)
    t = np.linspace(0.0, t_end, samples)
    state = profile.evaluate(t[None, :])
    r_i = state.r_i[0]
    rsw = rsw_frame(state.r_i[0, -1], state.v_i[0, -1])
    terms = {}
    for order in (3, 4):
        dg = gravity_i(r_i, order) - gravity_i(r_i, order - 1)
        terms[f"J{order}"] = rsw @ -simpson(dg, x=t, axis=0)
    return terms


def altitude_error_growth(dr0_i: np.ndarray, t_end: float, trajectory: dict) -> dict:
    """δr(t_end) [m] in RSW of an initial position error ``dr0_i`` (no velocity error), by
    δr̈ = ∂g/∂r (r(t)) δr along the truth (central differences of the J4 gravity), and the
    source's Eq. 63 δh0 cosh(√(2 ḡ/r̄) t) with the truth's mean ḡ and r̄ over [0, t_end]."""
    from scipy.integrate import solve_ivp
    from insfmu.physics.earth import gravity_i
    from insfmu.study.analysis import rsw_frame
    profile, order = _profile(trajectory)

    def r_at(t):
        return profile.evaluate(np.array([[t]])).r_i[0, 0]

    def gradient(r):
        h = 1.0
        return np.column_stack([(gravity_i(r + h * e, order) - gravity_i(r - h * e, order)) / (2 * h)
                                for e in np.eye(3)])

    def rate(t, y):
        return np.concatenate([y[3:], gradient(r_at(t)) @ y[:3]])

    solution = solve_ivp(rate, (0.0, t_end), np.concatenate([dr0_i, np.zeros(3)]), method="DOP853",
                         rtol=1e-10, atol=1e-9, max_step=5.0)
    end = profile.evaluate(np.array([[t_end]]))
    dr = rsw_frame(end.r_i[0, 0], end.v_i[0, 0]) @ solution.y[:3, -1]
    t = np.linspace(0.0, t_end, 1801)
    r_i = profile.evaluate(t[None, :]).r_i[0]
    r_mean = float(np.linalg.norm(r_i, axis=-1).mean())
    g_mean = float(np.linalg.norm(gravity_i(r_i, order), axis=-1).mean())
    h0 = float(np.linalg.norm(dr0_i))
    return {"rsw": dr, "eq63": h0 * math.cosh(math.sqrt(2 * g_mean / r_mean) * t_end), "g_mean": g_mean,
            "r_mean": r_mean}


def accelerometer_floor(t_end: float, scale_factor_ppm: float, bias_ug: float, trajectory: dict,
                        samples: int = 4001) -> dict:
    """The largest ‖δr(T)‖ the accelerometer's scale-factor and bias uncertainties give over
    [0, T] (every axis at its bound): s ∫₀ᵀ (T − t) ‖f(t)‖ dt + √3 b T²/2, with f = a − g(r)
    the truth's specific force; also ∫₀ᵀ ‖f‖ dt, the velocity the accelerometers sense."""
    from scipy.integrate import simpson
    from insfmu.physics.earth import gravity_i
    profile, order = _profile(trajectory)
    t = np.linspace(0.0, t_end, samples)
    state = profile.evaluate(t[None, :])
    f = np.linalg.norm(state.a_i[0] - gravity_i(state.r_i[0], order), axis=-1)
    s, b = scale_factor_ppm * 1e-6, bias_ug * UG
    scale = s * simpson((t_end - t) * f, x=t)
    bias = math.sqrt(3) * b * t_end ** 2 / 2
    return {"sensed_dv": float(simpson(f, x=t)), "scale_factor_m": float(scale), "bias_m": float(bias),
            "bound_m": float(scale + bias)}


def gravity_model(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    src, factor = values["figure44"], values["factor"]
    j2 = table.family("5.3 gravity order in the algorithm")[2.0][0]
    j4 = table.base()[0]
    measured = np.array([j2[f"final.velocity_{a}"] - j4[f"final.velocity_{a}"] for a in "RSW"])
    terms = zonal_velocity_error(src["time_s"], trajectory)
    predicted = terms["J3"] + terms["J4"]
    rows = [{"": name, "δv_R [m/s]": v[0], "δv_S [m/s]": v[1], "δv_W [m/s]": v[2], "‖δv‖ [m/s]": float(np.linalg.norm(v))}
            for name, v in (("ours: J2 − J4 algorithm", measured), ("−∫ J3 term", terms["J3"]),
                            ("−∫ J4 term", terms["J4"]), ("−∫ J3 + J4", predicted))]
    norm = float(np.linalg.norm(measured))
    close = float(np.linalg.norm(measured - predicted) / np.linalg.norm(predicted))
    j4_norm, j3_norm = float(np.linalg.norm(terms["J4"])), float(np.linalg.norm(terms["J3"]))
    explanation = (
        f"Our difference at {src['time_s']:g} s is {norm * 1e3:.3g} mm/s against the source's "
        f"{src['velocity_difference_m_s'] * 1e3:g} ({norm / src['velocity_difference_m_s']:.3g}×); the integral of "
        f"the missing zonal terms along the truth gives it to {close:.2g} of it. The J3 term lies along "
        f"{_axis(terms['J3'])} ({j3_norm * 1e3:.3g} mm/s), the J4 term along {_axis(terms['J4'])} "
        f"({j4_norm * 1e3:.3g} mm/s): J4 alone is {j4_norm / src['velocity_difference_m_s']:.3g}× the "
        f"source's figure, J3 alone {j3_norm / src['velocity_difference_m_s']:.3g}×: "
        + _which_term({"J3": j3_norm, "J4": j4_norm, "J3 + J4": norm}, src["velocity_difference_m_s"], factor))
    return Finding("J2 instead of J4 in the algorithm", src["cite"], src["text"], rows, None,
                   agrees(norm, src["velocity_difference_m_s"], factor), explanation)


def _axis(vector_rsw: np.ndarray) -> str:
    """The RSW axis that holds most of ``vector_rsw``, and its share of the norm."""
    k = int(np.argmax(np.abs(vector_rsw)))
    return f"{'RSW'[k]} ({abs(vector_rsw[k]) / np.linalg.norm(vector_rsw):.3g} of it)"


def _which_term(terms: dict[str, float], theirs: float, factor: float) -> str:
    """Which of ``terms`` the source's figure agrees with (within ``factor``), said from the numbers."""
    matching = [name for name, value in terms.items() if agrees(value, theirs, factor)]
    closest = min(terms, key=lambda name: abs(math.log(terms[name] / theirs)))
    if not matching:
        return (f"none of {', '.join(terms)} is within ×{factor:g} of the source's figure (closest: {closest}); "
                f"what gravity its truth had is not known to us.")
    return f"within ×{factor:g} of the source's figure: {', '.join(matching)} (closest: {closest})."


def vertical_channel(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    src, factor = values["figure48"], values["factor"]
    error = table.family("6.3 initial altitude error")[src["initial_altitude_error_m"]][0]
    base = table.base()[0]
    t_end = float(error["whole run.end"])
    ours = np.array([error[f"final.position_{a}"] - base[f"final.position_{a}"] for a in "RSW"])
    profile, _ = _profile(trajectory)
    r0 = profile.evaluate(np.array([[0.0]])).r_i[0, 0]
    growth = altitude_error_growth(src["initial_altitude_error_m"] * r0 / np.linalg.norm(r0), t_end, trajectory)
    rows = [{"": "ours (7 m case − no-error case)", "δr_R [m]": ours[0], "δr_S [m]": ours[1], "δr_W [m]": ours[2]},
            {"": "δr̈ = ∂g/∂r δr along the truth", "δr_R [m]": growth["rsw"][0], "δr_S [m]": growth["rsw"][1],
             "δr_W [m]": growth["rsw"][2]},
            {"": "Eq. 63 with our mean g, r", "δr_R [m]": growth["eq63"], "δr_S [m]": None, "δr_W [m]": None},
            {"": "source, Figure 48", "δr_R [m]": src["altitude_error_m"], "δr_S [m]": None, "δr_W [m]": None}]
    close = float(np.linalg.norm(ours - growth["rsw"]) / np.linalg.norm(growth["rsw"]))
    explanation = (
        f"After {t_end:g} s of free navigation our altitude error from {src['initial_altitude_error_m']:g} m is "
        f"{ours[0]:.3g} m ({ours[0] / src['altitude_error_m']:.3g}× the source's {src['altitude_error_m']:g} m); "
        f"the gravity-gradient equation integrated along our trajectory gives {growth['rsw'][0]:.3g} m radial and "
        f"{growth['rsw'][1]:.3g} m along track, ours to {close:.2g} of it. Eq. 63 with our trajectory's mean g = "
        f"{growth['g_mean']:.4g} m/s² and r = {growth['r_mean'] / 1e3:.6g} km gives {growth['eq63']:.3g} m "
        f"({growth['eq63'] / src['altitude_error_m']:.3g}× the source's"
        + ("; the source's figure is Eq. 63's, not a navigation run's" if agrees(growth["eq63"], src["altitude_error_m"], 1.1)
           else "") + f"). Eq. 63 is the vertical channel alone (horizontal motion held); along the trajectory the "
        f"radial error also feeds an along-track one ({abs(growth['rsw'][1]) / abs(growth['rsw'][0]):.3g} times the "
        f"radial here), and our radial error is {ours[0] / growth['eq63']:.3g}× Eq. 63's.")
    return Finding("vertical channel on the mission", src["cite"], src["text"], rows, None,
                   agrees(ours[0], src["altitude_error_m"], factor), explanation)


def accelerometer_floor_finding(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    src = values["table12"]
    base = table.base()
    t_fix = float(np.median([row[f"{BEFORE_FIX}.end"] for row in base]))
    sf, bias = isa["accel_scale_factor_ppm_uncertainty"], isa["accel_bias_ug_uncertainty"]
    floor = accelerometer_floor(t_fix, sf, bias, trajectory)
    ours = [row[f"{BEFORE_FIX}.position"] for row in base]
    within = all(v <= floor["bound_m"] for v in ours)
    rows = [{"ours, each draw [m]": ", ".join(f"{v:.3g}" for v in ours), "bound [m]": floor["bound_m"],
             "scale-factor part [m]": floor["scale_factor_m"], "bias part [m]": floor["bias_m"],
             "sensed Δv [m/s]": floor["sensed_dv"], "source [m]": src["before_position_corrections_m"][0]}]
    explanation = (
        f"Before the first fix ({t_fix:g} s) the accelerometers sense {floor['sensed_dv']:.3g} m/s; the "
        f"scale-factor uncertainty ({sf:g} ppm) over it gives at most {floor['scale_factor_m']:.3g} m and the bias "
        f"uncertainty ({bias:g} µg per axis) {floor['bias_m']:.3g} m: {floor['bound_m']:.3g} m in all. Our draws "
        f"({', '.join(f'{v:.3g}' for v in ours)} m) are {'within' if within else 'NOT within'} it; the source's "
        f"{src['before_position_corrections_m'][0]:g} m is {src['before_position_corrections_m'][0] / floor['bound_m']:.2g} "
        f"of it: the zero-error floor is the Quasar table's accelerometer terms, not the GNSS (no fix before "
        f"{t_fix:g} s).")
    return Finding("zero-error floor before the first fix", f"{src['cite']} (zero row)",
                   "0.52 m before position corrections with no initial error", rows, None, within, explanation)


# -- sensor selection and the allowable error budget (issue 16 item 4) ---------------------------
#: the sweep of ``sensor_selection.toml``: one case per ISA preset (ImuSensor and SensorCorrection)
PRESET_SWEEP = "ISA preset"


@dataclass(frozen=True)
class Tally:
    """One requirement of DESIGN §7 over a case's draws."""

    passed: int                  #: draws meeting it
    draws: int                   #: draws in which it was measured
    margin: float | None         #: limit − the largest value over the draws (negative: missed by), its unit


def requirement_tally(draws: list[dict]) -> dict[str, Tally]:
    """Each requirement of :data:`insfmu.study.analysis.REQUIREMENTS` over ``draws`` (rows of
    a campaign table): how many draws pass it (their ``requirement.NAME.passed``) and its worst
    margin (limit − max of ``requirement.NAME``)."""
    from insfmu.study.analysis import REQUIREMENTS
    tally = {}
    for name, limit, _ in REQUIREMENTS:
        values = [row[f"requirement.{name}"] for row in draws if row.get(f"requirement.{name}") is not None]
        passed = sum(row.get(f"requirement.{name}.passed") is True for row in draws)
        tally[name] = Tally(passed, len(values), limit - max(values) if values else None)
    return tally


def _tally_text(t: Tally) -> str:
    return "—" if not t.draws else f"{t.passed}/{t.draws} ({t.margin:+.3g})"


def _saturates(preset: str, trajectory: dict, end: float) -> str:
    """Why preset ``preset`` (one of imu_fmu/presets/) loses the attitude, if its gyro range
    is below the truth's spin peak (the Trajectory parameters ``trajectory`` over the
    defaults: ``spin_rate_peak``, from ``t_spin_start``, before ``end``): the clause saying
    so, else ''."""
    from imu_fmu.presets import preset_names, read_preset
    from trajectory_fmu.trajectory import default_parameters
    truth = {**default_parameters(), **trajectory}
    spin = truth["spin_rate_peak"] * 180 / math.pi
    if preset not in preset_names() or truth["t_spin_start"] >= end:
        return ""
    range_ = read_preset(preset)["gyro_range_deg_s"]
    return (f" (its gyro range, {range_:g} deg/s, is below the spin's {spin:.3g} deg/s from "
            f"{truth['t_spin_start']:g} s: its gyros saturate)" if range_ < spin else "")


def sensor_selection(table: Table, values: dict, isa: dict, trajectory: dict) -> Finding:
    """Issue 16 item 4, DESIGN §7: for each ISA preset, the draws meeting each requirement and
    its worst margin; a preset is selected if it meets every requirement in every draw, a
    preset whose gyros saturate in the final spin (``trajectory``'s) is said to."""
    from insfmu.study.analysis import REQUIREMENTS
    units = {name: unit for name, _, unit in REQUIREMENTS}
    window = (min(r[f"{WHOLE}.start"] for r in table.rows), max(r[f"{WHOLE}.end"] for r in table.rows))
    rows, selected, missed = [], [], []
    for preset, draws in table.family(PRESET_SWEEP).items():
        tally = requirement_tally(draws)
        every = sum(all(row.get(f"requirement.{n}.passed") is not False for n in tally) for row in draws)
        rows.append({"ISA preset": preset, **{f"{n} [{units[n]}]": _tally_text(t) for n, t in tally.items()},
                     "all": f"{every}/{len(draws)}"})
        if every == len(draws):
            used, tightest = max((1 - t.margin / limit, n) for (n, limit, _), t in zip(REQUIREMENTS, tally.values())
                                 if t.draws)
            selected.append(f"{preset} (its tightest row {tightest}, at {100 * used:.0f} % of the limit)")
        else:
            worst = sorted((t.margin / limit, n) for (n, limit, _), t in zip(REQUIREMENTS, tally.values())
                           if t.passed < t.draws)
            missed.append(f"{preset} misses " + ", ".join(
                f"{n} in {tally[n].draws - tally[n].passed} of {tally[n].draws} draws (worst by "
                f"{-tally[n].margin:.3g} {units[n]}{_rounding_fills_the_row(str(preset), n, -tally[n].margin, values)})"
                for _, n in worst) + _saturates(str(preset), trajectory, window[1]))
    counts = {len(d) for d in table.family(PRESET_SWEEP).values()}
    explanation = (f"Each cell: the draws meeting the requirement out of those measuring it, and (in brackets) the "
                   f"worst margin over them, limit − largest value, in the column's unit (negative: missed by). Over "
                   f"{'/'.join(map(str, sorted(counts)))} Monte Carlo draws of {window[0]:g}–{window[1]:g} s, each "
                   f"preset both the true and the calibrated ISA, the presets meeting "
                   f"every requirement in every draw: {', '.join(selected) or 'none'}. "
                   + "; ".join(missed) + ("." if missed else ""))
    return Finding("sensor selection: DESIGN §7 per ISA preset", "DESIGN §7; issue 16 item 4",
                   "the source ran its Table 10 ISA (the Quasar 3000) alone and offers the model to set a mission's "
                   "sensor requirements (§9)", rows, None, None, explanation)


def _rounding_fills_the_row(preset: str, row: str, missed_by: float, values: dict) -> str:
    """The clause for a preset missing an increment row (:data:`INCREMENT_ROWS`) by ``missed_by``,
    less than its own LSB q, q being the row's limit within ×``values['significant_ratio']``: its
    rounding with residual carry errs by up to one LSB on an interval (r_(k−1) − r_k,
    :mod:`imu_fmu.quantisation`), so any other error on the interval where it nears q crosses the
    row. '' otherwise (a miss of more than one LSB has another cause: a saturation, a large term)."""
    from imu_fmu.presets import preset_names, read_preset
    from insfmu.study.analysis import REQUIREMENTS
    if row not in INCREMENT_ROWS or preset not in preset_names():
        return ""
    parameter, sensor, _ = INCREMENT_ROWS[row]
    lsb = read_preset(preset).get(parameter) or 0.0
    limit, unit = next((limit, unit) for name, limit, unit in REQUIREMENTS if name == row)
    significant = values["significant_ratio"]
    if lsb <= 0 or missed_by >= lsb or not 1 / significant <= lsb / limit <= significant:
        return ""
    return (f": its {sensor} LSB of {lsb:.4g} {unit} is the row's {limit:.4g} {unit} ({lsb / limit:.3g}×), its "
            f"rounding alone errs by up to one LSB on an interval, so the other errors cross the row where it "
            f"nears one")


def _sensor_row(term: str) -> tuple[str, float, str, float] | None:
    """The DESIGN §7 row on the ISA's own coefficient that ``term`` (a calibration
    uncertainty, ``COEFFICIENT_uncertainty``) is judged by, if any: (row, limit, unit,
    divisor from the term's unit to the row's)."""
    from insfmu.study.analysis import REQUIREMENTS, SENSOR_ROWS
    limits = {name: (limit, unit) for name, limit, unit in REQUIREMENTS}
    for row, (coefficient, divisor) in SENSOR_ROWS.items():
        if term == f"{coefficient}_uncertainty":
            return row, *limits[row], divisor
    return None


#: DESIGN §7's rows on one interval's Δv and Δθ errors, which the sensor's rounding shares: row →
#: (the ISA parameter of its LSB, the sensor, the row as said)
SPEED_INCREMENT = "speed increment (per interval, sensor axes)"
ATTITUDE_INCREMENT = "attitude increment (per interval, sensor axes)"
INCREMENT_ROWS = {SPEED_INCREMENT: ("accel_lsb_m_s", "accelerometer", "speed-increment"),
                  ATTITUDE_INCREMENT: ("gyro_lsb_rad", "gyro", "attitude-increment")}


def _terms(names: list[str], among: list[str] | None = None) -> str:
    """``names`` (sensor terms) said as a group: the gyro's or the accelerometer's terms when
    they are every term of one sensor among ``among`` (default: ``names``), else listed."""
    among = names if among is None else among
    for prefix, sensor in (("gyro_", "the gyro terms"), ("accel_", "the accelerometer terms")):
        if all(n.startswith(prefix) for n in names) and set(names) == {n for n in among if n.startswith(prefix)}:
            return sensor
    return ", ".join(names)


def _judged_on(terms: list[str], judged: dict[str, tuple[str, ...] | None]) -> str:
    """The clause naming the rows each term was judged on (``judged``: term → rows, None or
    missing: every measured row): one clause when every term was judged on the same rows,
    else one per group of terms."""
    groups: dict[tuple[str, ...] | None, list[str]] = {}
    for term in terms:
        groups.setdefault(judged.get(term), []).append(term)
    said = {rows: "every measured row" if rows is None else ", ".join(rows) for rows in groups}
    if len(groups) == 1:
        return f", judged on {next(iter(said.values()))}"
    return ", judged on " + "; on ".join(f"{said[rows]} for {_terms(names, terms)}" for rows, names in groups.items())


def _rounding_shares_the_row(row: str, terms: list[str], among: list[str], isa: dict, preset: str,
                             ratios: dict[str, float | None], significant: float) -> str:
    """The sentence on how much of the increment ``row`` (:data:`INCREMENT_ROWS`) its sensor's
    rounding takes, for ``terms`` (those of ``among`` judged on that row): its quantisation with
    residual carry errs by less than one LSB q on any interval (r_(j−1) − r_k,
    :mod:`imu_fmu.quantisation`), so the terms share what q leaves of the row's limit; those whose
    budget is ``preset``'s own value within ×``significant`` (``ratios``: allowed / preset's) are
    said to have no room left. '' when no term is judged there or the ISA does not quantise."""
    from insfmu.study.analysis import REQUIREMENTS
    parameter, sensor, said = INCREMENT_ROWS[row]
    lsb = isa.get(parameter) or 0.0
    if not terms or lsb <= 0:
        return ""
    limit, unit = next((limit, unit) for name, limit, unit in REQUIREMENTS if name == row)
    share, who = lsb / limit, _terms(terms, among)
    text = (f" On the {said} row, {preset}'s {sensor} LSB of {lsb:.4g} {unit} is {share:.3g}× the row's "
            f"{limit:.4g} {unit}: its rounding alone errs by less than one LSB on any interval, ")
    if share >= 1 / significant:
        text += (f"nearly the whole row, and {who} share what it leaves: they cross the limit on the rare "
                 f"intervals whose rounding nears a whole LSB.")
    else:
        text += f"and leaves most of the row to {who}."
    tight = [t for t in terms if ratios.get(t) is not None and ratios[t] < significant]
    if tight:
        budget = "its budget is" if len(tight) == 1 else "their budgets are"
        text += (f" {', '.join(tight)}: {budget} {preset}'s own value within ×{significant:g}: the rounding "
                 f"takes the row, {preset} has no room left on it.")
    return text


def _random_terms_agree(uniform: tuple[float, float], arw: tuple[float, float], rate_hz: float) -> str:
    """The budget of the per-sample uniform gyro error ±m (``uniform``: passes, fails [deg/h])
    as an angle random walk, N = m·√(τ0/3) at τ0 = 1/``rate_hz`` (IEEE 952 C.1.1,
    :func:`imu_fmu.noise.uniform_max_to_random_walk`; deg/h·√s = 1/60 deg/√h), beside the
    angle random walk's own budget (``arw``: passes, fails [deg/√h]): one white rate noise
    both, the two brackets should overlap."""
    from imu_fmu.noise import uniform_max_to_random_walk
    low, high = (float(uniform_max_to_random_walk(m, 1.0 / rate_hz)) / 60.0 for m in uniform)
    overlap = max(low, arw[0]) <= min(high, arw[1])
    return (f"The uniform term's {uniform[0]:.3g}–{uniform[1]:.3g} deg/h at {rate_hz:g} Hz is an angle random "
            f"walk of {low:.3g}–{high:.3g} deg/√h (N = m√(τ0/3)), beside the angle random walk's own "
            f"{arw[0]:.3g}–{arw[1]:.3g}: " + ("the two random terms give one budget." if overlap else
                                              "the two random terms do not give one budget."))


def error_budget(folder: Path, values: dict, isa: dict, preset: str,
                 judged: dict[str, tuple[str, ...] | None] | None = None) -> Finding:
    """Issue 16 item 4: the allowable error budget of ``folder/budget.csv``
    (:func:`insfmu.study.campaign_cluster.write_budgets`): for each sensor term the largest
    value meeting the requirements judged in every draw (``judged``: parameter → the rows,
    None: every one), beside its value in ``isa`` (the campaign's ISA, the preset ``preset``)
    and beside DESIGN §7's row on that coefficient, where there is one: the allowed value
    over the row's limit says whether the row or the mission's navigation sets the budget
    (alike within ``values['significant_ratio']``)."""
    with open(Path(folder) / "budget.csv", newline="") as stream:
        entries = [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(stream)]
    significant = values["significant_ratio"]
    rows, parts, readings, ratios = [], [], [], {}
    for entry in entries:
        term = str(entry["parameter"]).split(".", 1)[1]
        default = isa.get(term)
        allowed = entry["passes"]
        ratio = ratios[term] = allowed / default if allowed is not None and default else None
        sensor = _sensor_row(term)
        to_row = None if sensor is None or allowed is None else allowed / sensor[3] / sensor[1]
        rows.append({"term": term, preset: default, "allowed (passes)": allowed, "fails at": entry["fails"],
                     "missed there": entry["missed"], f"allowed / {preset}": ratio,
                     "DESIGN §7 row": None if sensor is None else f"{sensor[0]} < {sensor[1]:g} {sensor[2]}",
                     "allowed / row": to_row, "evaluations": entry["evaluations"], "note": entry["note"]})
        if allowed is None:
            parts.append(f"{term}: already {entry['low']:g} misses {entry['missed']}")
        elif entry["fails"] is None:
            parts.append(f"{term}: still meets every requirement at {entry['high']:g}, the top of the search")
        else:
            parts.append(f"{term}: allowed up to {allowed:.3g} (fails at {entry['fails']:.3g} on "
                         f"{entry['missed']})" + ("" if ratio is None else f", {ratio:.3g}× {preset}'s"))
        if to_row is not None and entry["fails"] is not None:
            row, limit, unit, divisor = sensor
            if to_row > significant:
                verdict = (f"{to_row:.2g}× the row's {limit:g} {unit}: the row, not the navigation, sets this "
                           f"budget")
            elif to_row < 1 / significant:
                verdict = (f"{1 / to_row:.2g}× tighter than the row's {limit:g} {unit}: a sensor meeting the row "
                           f"can miss {entry['missed']}")
            else:
                verdict = f"the row's {limit:g} {unit} within ×{significant:g}: the row is what the navigation asks"
            readings.append(f"{'an' if row[0] in 'aeiou' else 'a'} {row} up to {allowed / divisor:.3g} {unit}, "
                            f"{verdict}")
    terms = [str(e["parameter"]).split(".", 1)[1] for e in entries]
    rows_of = {str(p).split(".", 1)[1]: None if r is None else tuple(r) for p, r in (judged or {}).items()}
    explanation = (f"Bisection on the batch engine, the other terms at {preset}'s values, each term given "
                   f"to the true sensor and to the correction alike{_judged_on(terms, rows_of)}: "
                   + "; ".join(parts) + ".")
    if readings:
        explanation += " Read for a sensor specification: the navigation allows " + "; ".join(readings) + "."
    for row in INCREMENT_ROWS:
        explanation += _rounding_shares_the_row(row, [t for t in terms if row in (rows_of.get(t) or ())], terms,
                                                isa, preset, ratios, significant)
    bracket = {str(e["parameter"]).split(".", 1)[1]: (e["passes"], e["fails"]) for e in entries
               if e["passes"] is not None and e["fails"] is not None}
    if {"gyro_random_max_deg_h", "gyro_arw_deg_rt_h"} <= set(bracket) and isa.get("sample_rate_hz"):
        explanation += " " + _random_terms_agree(bracket["gyro_random_max_deg_h"], bracket["gyro_arw_deg_rt_h"],
                                                 isa["sample_rate_hz"])
    return Finding("allowable error budget", "DESIGN §7; issue 16 item 4",
                   "no budget: the source judged its Table 10 ISA alone", rows, None, None, explanation)


#: campaign file (scenarios/campaigns/NAME.toml, its output folder NAME) → its findings; those
#: of the second group also need the truth trajectory
FAMILIES = {"source8": ((table11, accelerometer_random_walk, gyro_random_walk, accelerometer_bias,
                         gyro_bias, accelerometer_scale_factor, gyro_scale_factor, ins_rate, doubled_rate),
                        (tables12_13, initial_position, accelerometer_floor_finding)),
            "source8_coast": ((), (tables12_13_coast,)),
            "vertical_channel": ((), (vertical_channel,)), "gravity_model": ((), (gravity_model,)),
            "validation": ((ideal_rate, attitude_functions, calibration, temperature, random_error, hybridisation), ()),
            "validation_replay": ((replay,), ()), "gnss_rate": ((gnss_rate,), ()),
            "sensor_selection": ((), (sensor_selection,))}
#: campaign files of ``[[budget]]`` entries alone (their output folder holds budget.csv, no table)
BUDGETS = ("error_budget",)
CAMPAIGNS = ROOT / "scenarios" / "campaigns"


def build(campaigns: Path, values: dict) -> tuple[list[Finding], list[str]]:
    """The findings of every campaign in ``campaigns`` (folders named as the files) that exists,
    each judged with the ISA and trajectory of its own campaign file's base; and the names of
    the campaigns read."""
    from insfmu.study import campaign_file
    from insfmu.study.report import isa_parameters
    found, read = [], []
    for name, (plain, with_truth) in FAMILIES.items():
        folder = Path(campaigns) / name
        if not (folder / "table.csv").is_file():
            continue
        read.append(name)
        table = read_table(folder)
        base = campaign_file.load(CAMPAIGNS / f"{name}.toml").scenario
        isa = isa_parameters(base.component("ImuSensor").parameters)
        trajectory = dict(base.component("Trajectory").parameters)
        found += [function(table, values, isa) for function in plain]
        found += [function(table, values, isa, trajectory) for function in with_truth]
    for name in BUDGETS:
        folder = Path(campaigns) / name
        if (folder / "budget.csv").is_file():
            read.append(name)
            campaign = campaign_file.load(CAMPAIGNS / f"{name}.toml")
            bound = campaign.scenario.component("ImuSensor").parameters
            judged = {b.parameters[0]: b.requirements for b in campaign.budgets}
            found.append(error_budget(folder, values, isa_parameters(bound), bound.get("preset", DEFAULT_PRESET),
                                      judged))
    return found, read


# -- output ---------------------------------------------------------------------------------
def markdown(findings: list[Finding], values: dict, campaigns: list[str]) -> str:
    ours = [n for n in ("sensor_selection", "error_budget") if n in campaigns]
    default = (f"; {' and '.join(f'`{n}`' for n in ours)} on the default mission, with our GNSS receiver"
               if ours else "")
    lines = ["# Validation against the source: its §7 set and §8 study beside ours", "",
             f"Campaigns {', '.join(f'`scenarios/campaigns/{n}.toml`' for n in campaigns)} (source-like GNSS over "
             f"the whole mission where fixes are used{default}); the source's values: "
             f"`scenarios/campaigns/source8_values.toml`. Ours: the median of a case's draws. Magnitudes agree "
             f"within ×{values['factor']:g}; a change is significant beyond ×{values['significant_ratio']:g}. "
             f"Every verdict and every number in the text below is computed (`insfmu/study/validation_report.py`).", "",
             "| finding | source | trend agrees | magnitude agrees |", "|---|---|---|---|"]
    lines += [f"| {f.name} | {f.cite} | {_fmt(f.trend)} | {_fmt(f.magnitude)} |" for f in findings]
    for f in findings:
        lines += ["", f"## {f.name} ({f.cite})", "", f"Source: {f.source}.", "", f.explanation, ""]
        if f.rows:
            keys = list(dict.fromkeys(k for row in f.rows for k in row))
            lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
            lines += ["| " + " | ".join(_fmt(row.get(k)) for k in keys) + " |" for row in f.rows]
        lines += [f"\n![{plot['y']}]({plot['file']})" for plot in f.plots]
    return "\n".join(lines) + "\n"


def _plot(plot: dict) -> bytes:
    import io
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for series in plot["series"]:
        if series.low is not None:
            line, = ax.plot(series.x, series.y, "o-", label=series.label)
            ax.fill_between(series.x, series.low, series.high, color=line.get_color(), alpha=0.25)
        else:
            ax.plot(series.x, series.y, "s--", color="black", label=series.label)
    ax.set_xlabel(plot["x"])
    ax.set_ylabel(plot["y"])
    if plot["log_x"]:
        ax.set_xscale("log")
    ys = [y for s in plot["series"] for y in (s.high or s.y) if y is not None]
    if ys and min(ys) > 0 and max(ys) / min(ys) > 100:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def write(findings: list[Finding], values: dict, campaigns: list[str], out: Path) -> None:
    """``validation.md``, ``validation.json`` and the plots in ``out``, each atomically (the
    plots that carry their series: those of a finding kept by :func:`read_report` are there)."""
    out = Path(out)
    for f in findings:
        for plot in (plot for plot in f.plots if "series" in plot):
            png = _plot(plot)
            atomic_write(out / plot["file"], lambda stream, png=png: stream.write(png), binary=True)
    text = markdown(findings, values, campaigns)
    atomic_write(out / "validation.md", lambda stream: stream.write(text))
    data = {"campaigns": campaigns, "findings": [
        {"name": f.name, "cite": f.cite, "source": f.source, "trend": f.trend, "magnitude": f.magnitude,
         "explanation": f.explanation, "rows": f.rows} for f in findings]}
    atomic_write(out / "validation.json", lambda stream: json.dump(data, stream, indent=1, default=_json))


_IMAGE = re.compile(r"!\[(.*)\]\(([^()]*)\)")


def read_report(folder: Path) -> tuple[list[Finding], list[str]]:
    """The findings and campaigns of the report :func:`write` left in ``folder``: each
    finding from ``validation.json``, its plots (file and label, the png beside) from the
    image lines of its section of ``validation.md``; :func:`markdown` of them gives that
    file back."""
    folder = Path(folder)
    if not all((folder / name).is_file() for name in ("validation.json", "validation.md")):
        raise FileNotFoundError(f"{folder}: no validation.json and validation.md to update; write the report "
                                "whole (without --update)")
    data = json.loads((folder / "validation.json").read_text())
    lines = (folder / "validation.md").read_text().splitlines()
    headings = {f"## {f['name']} ({f['cite']})": f for f in data["findings"]}
    starts = [k for k, line in enumerate(lines) if line in headings] + [len(lines)]
    if len(starts) - 1 != len(headings):
        raise ValueError(f"{folder / 'validation.md'}: its sections are not the findings of validation.json; "
                         "write the report whole (without --update)")
    findings = []
    for start, end in zip(starts, starts[1:]):
        f = headings[lines[start]]
        plots = [{"file": m.group(2), "y": m.group(1)} for line in lines[start:end] if (m := _IMAGE.fullmatch(line))]
        findings.append(Finding(f["name"], f["cite"], f["source"], f["rows"], f["trend"], f["magnitude"],
                                f["explanation"], plots))
    return findings, data["campaigns"]


def updated(previous: list[Finding], found: list[Finding]) -> list[Finding]:
    """``previous`` with each finding of ``found`` in place of the one of the same name, the
    new ones after them."""
    new = {f.name: f for f in found}
    kept = [new.pop(f.name, f) for f in previous]
    return kept + [f for f in found if f.name in new]


def _json(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(type(value))


def main(argv: list[str] | None = None) -> int:
    from insfmu.cosim.outfolder import OUTCOME_FILES, OutputFolder, check_outcome
    parser = argparse.ArgumentParser(prog="python -m insfmu.study.validation_report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--campaigns", type=Path, default=Path("results") / "campaigns",
                        help="folder of the campaigns' output folders (default results/campaigns)")
    parser.add_argument("--out", type=Path, default=Path("results") / "validation",
                        help="where the report goes (default results/validation)")
    parser.add_argument("--update", action="store_true",
                        help="keep the report in --out: the findings of the campaigns found replace theirs, "
                             "the others stay as they were (their text, tables and plots)")
    args = parser.parse_args(argv)
    try:
        if args.update:
            check_outcome(args.out, "validation")
        clear = (".*.tmp",) if args.update else (*OUTCOME_FILES, "*.png")
        with OutputFolder(args.out, "validation report", clear=clear) as folder:
            previous, before = read_report(args.out) if args.update else ([], [])
            values = load_values()
            findings, read = build(args.campaigns, values)
            if not findings:
                raise FileNotFoundError(f"no campaign table under {args.campaigns} (one of "
                                        f"{', '.join((*FAMILIES, *BUDGETS))}); run insfmu campaign on their files first")
            write(updated(previous, findings), values, list(dict.fromkeys([*before, *read])), args.out)
            folder.done()
    except (FileNotFoundError, ValueError, KeyError) as error:   # OutputError is a ValueError
        print(f"error: {error}", file=sys.stderr)
        return 2
    for f in findings:
        print(f"{f.name}: trend {_fmt(f.trend)}, magnitude {_fmt(f.magnitude)}")
    print(f"wrote {args.out / 'validation.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
