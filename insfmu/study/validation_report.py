"""Runs the validation scenarios (``scenarios/validation/``, issue 6 item 4) on the batch
engine — the FMUs' block code, all draws of a case as lanes of one batch (lane k is the FMU
run of seed + k bit for bit: ``tests/test_batch.py``) — and writes ONE comparison report
with the source's findings (DESIGN §8) beside ours.

    python -m insfmu.study.validation_report [--stop-time T] [--out DIR] [--cases NAME|FAMILY ...]
                                       [--fmus DIR] [--draws N] [--jobs J] [--set Component.param=value ...]
    python -m insfmu.study.validation_report --rerender --out DIR   (findings again, from DIR's JSON)

For every case: the maxima of |δr| and |δv| over the segments the source uses (release to
the first fix used = "before position corrections", release to the first velocity update =
"before velocity corrections", 390–3345 s, whole run) and the final errors; then per family
the source's figure, ours, and whether trend and magnitude agree and, if not, why.
Writes ``validation.md`` and ``validation.json`` in ``--out`` (default
``results/validation``). A window (``--stop-time``) is honoured: a segment the window
does not reach is reported as such and its agreement left open (None).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import subprocess
import sys
import time as wallclock
from fractions import Fraction
from pathlib import Path

import numpy as np

from insfmu.cosim import ssp
from insfmu.cosim.atomic import atomic_write
from insfmu.cosim.batch import run_lanes, run_seeds
from insfmu.cosim.interrupts import leave
from insfmu.cosim.outfolder import OutputFolder, check_outcome
from insfmu.cosim.scenario import Scenario
from insfmu.study.campaign import FigureReducer

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "scenarios" / "validation"

#: DESIGN §8, the source's figures
SOURCE = {
    "table11": {0.0: (0.5, 0.6), 0.5: (23.5, 1.2), 1.0: (52.0, 2.0), 1.5: (78.0, 2.7), 2.0: (105.0, 2.9)},
    # attitude error [rad] → (pos before position corr., pos before velocity corr., pos 390–3345 s [m],
    #                         vel before velocity corr., vel 390–3345 s [m/s])
    "table12_13": {0.0: (0.52, 1.21, 1e-3, 0.6, 4.8e-3), 0.005: (69.7, 84.4, 6.3e-3, 42.1, 5.7e-3),
                   0.01: (139.8, 168.3, 1.2e-2, 84.3, 9.5e-3), 0.05: (684.0, 830.6, 6e-2, 415.4, 4.6e-2),
                   0.1: (1442.0, 1717.0, 0.12, 858.7, 9.2e-2)},
    "j2_vs_j4_dv_145s": 1.5e-3,
}
BEFORE_FIX, BEFORE_VU, CRUISE, WHOLE = ("release to first fix", "release to first velocity update",
                                        "390–3345 s", "whole run")
FACTOR = 2.0  # magnitudes "agree" within this factor
GNSS_NOTE = ("our GNSS has 1 m white + 2 m Gauss-Markov (600 s) position errors and 0.05 m/s white + "
             "0.02 m/s Gauss-Markov velocity errors, while the source's fixes were near-perfect "
             "(its 390–3345 s errors are mm-level): after the first fix our errors sit on the GNSS "
             "error floor, not on the INS error")


def load_cases(folder: Path = CASES) -> dict[str, dict]:
    """``cases.json`` written by ``scenarios/validation/generate.py``."""
    return json.loads((Path(folder) / "cases.json").read_text())


def select(names: list[str] | None, table: dict[str, dict]) -> list[str]:
    """Case names from names or family names (None → every case), in the table's order."""
    if not names:
        return list(table)
    wanted = set()
    for name in names:
        hits = [c for c, d in table.items() if c == name or d["family"] == name]
        if not hits:
            families = sorted({d["family"] for d in table.values()})
            raise ValueError(f"unknown case or family {name!r}; families: {', '.join(families)}")
        wanted.update(hits)
    return [c for c in table if c in wanted]


def prepare(name: str, stop_time: float | None = None, fmus: Path | None = None,
            overrides: dict | None = None, seed: int | None = None, folder: Path = CASES) -> Scenario:
    """The case's scenario, optionally cut to ``stop_time`` (at most its own stop time), with FMUs from ``fmus``, extra
    parameter ``overrides`` ({component: {parameter: value}}) and another run ``seed``."""
    scenario = ssp.load(Path(folder) / name)
    if overrides:
        scenario = scenario.with_parameters(overrides)
    if fmus is not None:
        scenario = dataclasses.replace(scenario, components=tuple(
            dataclasses.replace(c, source=Path(fmus).resolve() / c.source.name) for c in scenario.components))
    if stop_time is not None:  # a window, never past the case's own end (a replay's data)
        scenario = dataclasses.replace(scenario, stop_time=min(Fraction(str(stop_time)), scenario.stop_time))
    if seed is not None:
        scenario = dataclasses.replace(scenario, seed=seed)
    return scenario


class _ErrorsAt:
    """δr_i and δv_i of every lane at the recorded row nearest ``time`` (the J2-vs-J4
    check at 145 s; the end of the run, to compare cases as vectors)."""

    def __init__(self, time: float):
        self.time, self.best, self.position, self.velocity = time, np.inf, None, None

    def record(self, row: int, time: float, lanes) -> None:
        if abs(time - self.time) <= self.best:
            self.best = abs(time - self.time)
            self.position = lanes.output("Strapdown", "r_i") - lanes.output("Trajectory", "r_i")
            self.velocity = lanes.output("Strapdown", "v_i") - lanes.output("Trajectory", "v_i")


def run_case(name: str, draws: int = 1, progress=None, **kwargs) -> dict:
    """Run one case's ``draws`` draws (run seeds seed, seed+1, …) as one batch; the figures
    of each draw (segment maxima and final errors, as ``insfmu report`` computes them) and,
    over the draws, the largest of each segment maximum."""
    base = prepare(name, **kwargs)
    started = wallclock.perf_counter()
    stop = float(base.stop_time)
    reducer = FigureReducer(draws, float(base.start_time), stop)
    at_145, at_end = _ErrorsAt(145.0), _ErrorsAt(stop)
    run_lanes(base, run_seeds(base.seed, draws), [reducer, at_145, at_end])
    wall = wallclock.perf_counter() - started
    runs = []
    for k in range(draws):
        figures = reducer.figures(k, None)
        runs.append({"segments": figures["segments"],
                     "final": {"time": stop, **figures["final"], "position_i": at_end.position[k].tolist(),
                               "velocity_i": at_end.velocity[k].tolist()},
                     "wall_time": wall / draws})
        if stop >= 145.0:
            runs[-1]["v_error_i_145s"] = at_145.velocity[k].tolist()
    if progress:
        progress(f"{name}: {draws} draw(s) in {wall:.1f} s, final ‖δr‖ {runs[0]['final']['position']:.3g} m")
    worst = {seg: {key: max(r["segments"][seg][key] for r in runs) for key in runs[0]["segments"][seg]}
             for seg in runs[0]["segments"] if all(seg in r["segments"] for r in runs)}
    return {"stop_time": stop, "seeds": [base.seed + k for k in range(draws)],
            "draws": runs, "segments": worst, "final": runs[0]["final"],
            **({"v_error_i_145s": runs[0]["v_error_i_145s"]} if "v_error_i_145s" in runs[0] else {})}


# -- comparisons -------------------------------------------------------------------------
def _seg(result: dict, segment: str, key: str) -> float | None:
    found = result["segments"].get(segment)
    return None if found is None else found[key]


def _magnitude(ours: float | None, theirs: float) -> bool | None:
    if ours is None or theirs <= 0 or ours <= 0:
        return None
    return 1.0 / FACTOR <= ours / theirs <= FACTOR


def _increasing(values: list[float | None]) -> bool | None:
    known = [v for v in values if v is not None]
    if len(known) < 2:
        return None
    return all(b > a for a, b in zip(known, known[1:]))


def _finding(name, source, ours, trend, magnitude, why, rows=None) -> dict:
    return {"name": name, "source": source, "ours": ours, "trend_agrees": trend,
            "magnitude_agrees": magnitude, "why": why, "rows": rows or []}


def _family(results: dict, table: dict, family: str) -> list[tuple[str, dict, dict]]:
    return [(n, table[n], results[n]) for n in table if n in results and table[n]["family"] == family]


def fit_rates(results: dict, table: dict) -> dict | None:
    """E(f) = a/f^b over the ideal-rate cases run (final |δr| and |δv|)."""
    rows = _family(results, table, "ideal_rate")
    if len(rows) < 2:
        return None
    from nav_fmu.study import fit_power_law
    f = np.array([c["value"] for _, c, _ in rows], float)
    fit = {"f_hz": f.tolist(), "stop_time": rows[0][2]["final"]["time"]}
    for key in ("position", "velocity"):
        e = np.array([r["final"][key] for _, _, r in rows])
        fit[key] = {"E": e.tolist()}
        if np.all(e > 0):
            a, b, r2 = fit_power_law(f, e)
            fit[key].update(a=a, b=b, r2=r2)
    return fit


def compare(results: dict, table: dict, window: float | None) -> list[dict]:
    """The findings of DESIGN §8 with ours beside them."""
    short = window is not None and window < 3345.0
    window_note = (f"the run stopped at {window:g} s, not at the end of the mission (3390 s): segments "
                   "after it are missing and maxima are those of the window") if short else ""
    found = []

    fit = fit_rates(results, table)
    if fit is not None:
        pos = fit["position"]
        rows = [{"f_hz": f, "final_position_m": p, "final_velocity_m_s": v}
                for f, p, v in zip(fit["f_hz"], pos["E"], fit["velocity"]["E"])]
        b = pos.get("b")
        e = dict(zip(fit["f_hz"], pos["E"]))
        trend = None if b is None else b > 0
        knee = None
        if all(f in e for f in (100.0, 200.0, 400.0)):
            knee = (e[100.0] - e[200.0]) > (e[200.0] - e[400.0]) > 0
        ours = ("no fit (an error is zero)" if b is None else
                f"E_r = {pos['a']:.3g}/f^{b:.3g} m (r² {pos['r2']:.3f}) at t = {fit['stop_time']:g} s"
                + (f"; E_v = {fit['velocity']['a']:.3g}/f^{fit['velocity']['b']:.3g} m/s"
                   if "b" in fit["velocity"] else ""))
        why = ("DESIGN §8 gives the form of the law, not a and b, so the magnitude cannot be compared "
               "(any power law with b > 0 also gains less in absolute terms from 200 to 400 Hz than from "
               "100 to 200 Hz, so that check is weak). "
               "Ideal sensors and free navigation with J4 in the algorithm: what is left is the "
               "algorithm's discretisation error, which falls with the rate (b > 0 agrees).")
        if knee is not None:
            why += (" 200 Hz as the good rate: the gain 100→200 Hz is "
                    + ("larger" if knee else "not larger") + " than 200→400 Hz"
                    + (" (agrees)." if knee else " (disagrees)."))
        if window_note:
            why += " " + window_note + "; the source's E is the final error of the whole mission."
        found.append(_finding("ideal sensors: E(f) = a/f^b", "E(f) = a/f^b; 200 Hz is a good rate "
                              "(lower degrades, higher barely helps)", ours,
                              trend if knee is None else (trend and knee), None, why, rows))

    rows = []
    family = _family(results, table, "attitude_function")
    base = next((r for _, case, r in family if case["value"]["law"] == "none"), None)
    for name, case, r in family:
        law = case["value"]
        added = None  # the error the law adds: ‖δr(case) − δr(reference)‖ at the end, as vectors
        if base is not None and "position_i" in r["final"] and "position_i" in base["final"]:
            added = float(np.linalg.norm(np.subtract(r["final"]["position_i"], base["final"]["position_i"])))
        rows.append({"case": name, "law": law["law"], "axis": law.get("axis"),
                     "window_s": None if law["law"] == "none" else f"{law['start']:g}–{law['end']:g}",
                     "final_position_m": r["final"]["position"], "final_velocity_m_s": r["final"]["velocity"],
                     "added_position_m": added,
                     "max_velocity_m_s": _seg(r, WHOLE, "velocity"), "max_position_m": _seg(r, WHOLE, "position")})
    if rows:
        end = min(results[x["case"]]["final"]["time"] for x in rows)
        law_of = {x["case"]: table[x["case"]]["value"] for x in rows}
        laws = [x for x in rows if x["law"] != "none" and x["added_position_m"] is not None]
        early = [x for x in laws if law_of[x["case"]]["start"] < 100.0]  # stage 1
        orthogonal = [x["added_position_m"] for x in early if x["axis"] in (2, 3)]
        along = [x["added_position_m"] for x in early if x["axis"] == 1]
        late = [x for x in laws if x not in early and x["axis"] in (2, 3)]
        late_reached = [x for x in late if law_of[x["case"]]["end"] <= end]
        checks = []
        if orthogonal and along:
            checks.append(min(orthogonal) > max(along))
        if orthogonal and late_reached:
            checks.append(min(orthogonal) > max(x["added_position_m"] for x in late_reached))
        trend = all(checks) if checks else None
        ours = "; ".join(f"{x['case'].removeprefix('attitude_function_')}: adds {_fmt(x['added_position_m'])} m "
                         f"(final ‖δr‖ {x['final_position_m']:.4g} m)" for x in rows if x["law"] != "none")
        why = (f"Ours at t = {end:g} s: the error each law adds, ‖δr(case) − δr(reference)‖ as vectors. The source "
               "(§7.1.2, 200 Hz, ideal sensors, other turn-rate equations) gives no number. Our cases add a 0.05 "
               "rad/s, 10 s sine (Hann window) about body y or z (orthogonal to body x, the velocity and, nearly, the "
               "thrust) or about x early (0–60 s, stage 1), or about y late (285–345 s, stage 3); 'trend agrees' "
               "needs both orthogonal-early laws to add more than the along-x one and than the late one (when the "
               "run reaches its end). With ideal sensors the law adds the residual of the rotation and sculling "
               "compensation, which grows with ω × f and ω²; about x it is not zero because the profile's f_b is "
               "17–36° off body x in stage 1. The final norms themselves hardly move (the reference's own algorithm "
               "error, mostly the step at the stage-1 ignition and at the 55 s shock, is 50–100 times larger and "
               "adds as a vector), which is why the comparison is made on the added error.")
        if late and not late_reached:
            why += (f" The late law ({late[0]['window_s']} s) lies beyond the run's end: left out of the trend.")
        if window_note:
            why += " " + window_note + "."
        found.append(_finding("sensitivity to attitude functions",
                              "high turn rates orthogonal to the acceleration early on give more final error than "
                              "along it or later (early errors grow quadratically with time); no figure", ours,
                              trend, None, why, rows))

    j4 = results.get("ideal_rate_200hz")
    j2 = results.get("gravity_j2_200hz")
    if j4 is not None and j2 is not None:
        if "v_error_i_145s" in j4 and "v_error_i_145s" in j2:
            d = float(np.linalg.norm(np.subtract(j2["v_error_i_145s"], j4["v_error_i_145s"])))
            agrees = _magnitude(d, SOURCE["j2_vs_j4_dv_145s"])
            found.append(_finding("J2 instead of J4 in the algorithm", "1.5 mm/s at t = 145 s",
                                  f"{d * 1e3:.3g} mm/s at t = 145 s", None, agrees,
                                  "free navigation with ideal sensors at 200 Hz, J2 vs J4 gravity in the "
                                  "algorithm; our truth has the zonal terms J2, J3 and J4"
                                  + ("." if agrees else
                                     ": same order (mm/s) but not within the factor; what the J2 algorithm "
                                     "misses is the J3 and J4 acceleration along this trajectory, and how "
                                     "much of it the source's truth had (J3 or not) is not known to us."),
                                  [{"dv_145s_m_s": d}]))
        else:
            found.append(_finding("J2 instead of J4 in the algorithm", "1.5 mm/s at t = 145 s",
                                  "not measured", None, None, window_note or "t = 145 s not reached"))

    rows = []
    for name, case, r in _family(results, table, "initial_velocity_error"):
        src = SOURCE["table11"].get(case["value"])
        p, v = _seg(r, WHOLE, "position"), _seg(r, WHOLE, "velocity")
        if BEFORE_FIX not in r["segments"]:  # the window ends before the first fix: maxima not reached
            src_cmp = None
        else:
            src_cmp = src
        rows.append({"case": name, "dv0_m_s": case["value"], "source_position_m": src and src[0],
                     "position_m": p, "source_velocity_m_s": src and src[1], "velocity_m_s": v,
                     "position_agrees": src_cmp and _magnitude(p, src_cmp[0]),
                     "velocity_agrees": src_cmp and _magnitude(v, src_cmp[1])})
    if rows:
        trend = _increasing([x["position_m"] for x in rows])
        mags = [x[k] for x in rows if x["dv0_m_s"] > 0  # δv0 = 0: the floors, see why
                for k in ("position_agrees", "velocity_agrees") if x.get(k) is not None]
        ratios = [x["position_m"] / x["source_position_m"] for x in rows
                  if x["dv0_m_s"] > 0 and x["position_m"] and x["source_position_m"]]
        why = ("an initial velocity error integrates into position until the first fix (35 s, the default "
               "GNSS outage): our position maxima are reached there, ≈ δv0 × 33 s")
        if ratios:
            why += (f", {min(ratios):.2f}–{max(ratios):.2f} of the source's, whose ≈ δv0 × 47–52 s suggests its "
                    "first position correction came later than ours (or a velocity-error direction other than "
                    "our ECI x)")
        why += (". 'magnitude agrees' sums up the rows δv0 > 0. At δv0 = 0 our maxima are the floor of the Quasar 3000 ISA and of our GNSS (the maximum "
                "velocity error is reached after the first fix, while position-only updates absorb GNSS "
                "noise), the source's 0.5 m / 0.6 m/s its own floor; above it the velocity maxima are "
                "δv0 plus that floor. " + GNSS_NOTE + ".")
        if window_note:
            why += " " + window_note + "."
        found.append(_finding("table 11: initial velocity error", "max ‖δr‖ 0.5→105 m, max ‖δv‖ 0.6→2.9 m/s "
                              "for δv0 0→2 m/s", "see rows", trend,
                              all(mags) if mags else None, why, rows))

    rows = []
    for name, case, r in _family(results, table, "initial_attitude_error"):
        src = SOURCE["table12_13"].get(case["value"])
        ours = [_seg(r, BEFORE_FIX, "position"), _seg(r, BEFORE_VU, "position"), _seg(r, CRUISE, "position"),
                _seg(r, BEFORE_VU, "velocity"), _seg(r, CRUISE, "velocity")]
        keys = ("pos_before_fix_m", "pos_before_vu_m", "pos_390_3345_m", "vel_before_vu_m_s", "vel_390_3345_m_s")
        row = {"case": name, "attitude_error_rad": case["value"]}
        for k, key in enumerate(keys):
            row[key] = ours[k]
            row[f"source_{key}"] = src and src[k]
            row[f"{key}_agrees"] = src and _magnitude(ours[k], src[k])
        rows.append(row)
    if rows:
        trend = _increasing([x["pos_before_fix_m"] for x in rows])
        early = [x[f"{k}_agrees"] for x in rows if x["attitude_error_rad"] > 0  # 0: the floors, see why
                 for k in ("pos_before_fix_m", "pos_before_vu_m", "vel_before_vu_m_s")
                 if x.get(f"{k}_agrees") is not None]
        why = ("the attitude is never corrected, so the error tilts the thrust into the navigation frame: "
               "before the fixes it grows with the attitude error (the trend). 'magnitude agrees' sums up the "
               "columns before the velocity corrections for the non-zero errors; the zero row is the floor "
               "of our Quasar 3000 ISA and GNSS (ours 3 m before the first fix, the source's 0.52 m). "
               "Our maximum before the velocity corrections is the one before the first fix (the position "
               "updates then pull it down), the source's kept growing after it. Columns 390–3345 s cannot "
               "agree: " + GNSS_NOTE + "; our per-axis convention (the value about each body axis) may also "
               "differ from the source's.")
        if window_note:
            why += " " + window_note + "."
        found.append(_finding("tables 12/13: initial attitude error",
                              "max ‖δr‖ before position corrections 0.52→1442 m, before velocity corrections "
                              "1.21→1717 m; max ‖δv‖ before velocity corrections 0.6→858.7 m/s",
                              "see rows", trend, all(early) if early else None, why, rows))
        cruise = [x["pos_390_3345_m"] for x in rows]
        late = [x[f"{k}_agrees"] for x in rows for k in ("pos_390_3345_m", "vel_390_3345_m_s")
                if x.get(f"{k}_agrees") is not None]
        found.append(_finding("tables 12/13, 390–3345 s columns", "max ‖δr‖ 1e-3→0.12 m, max ‖δv‖ "
                              "4.8e-3→9.2e-2 m/s, growing with the attitude error",
                              "not reached" if all(v is None for v in cruise) else
                              f"max ‖δr‖ {min(v for v in cruise if v is not None):.3g}–"
                              f"{max(v for v in cruise if v is not None):.3g} m",
                              _increasing(cruise), all(late) if late else None,
                              GNSS_NOTE + "; our 390–3345 s errors are those of the GNSS, the same for "
                              "every attitude error." + (" " + window_note + "." if window_note else ""),
                              [{k: x[k] for k in ("case", "attitude_error_rad", "pos_390_3345_m",
                                                  "source_pos_390_3345_m", "vel_390_3345_m_s",
                                                  "source_vel_390_3345_m_s")} for x in rows]))

    rows = []
    for name, case, r in _family(results, table, "calibration"):
        rows.append({"case": name, "sensor": case["value"]["sensor"], "ppm": case["value"]["ppm"],
                     "position_m": _seg(r, WHOLE, "position"), "velocity_m_s": _seg(r, WHOLE, "velocity"),
                     "attitude_rad": max(_seg(r, WHOLE, a) for a in ("roll", "pitch", "yaw"))})
    if rows:
        by = {(x["sensor"], x["ppm"]): x for x in rows}
        trend = None
        ours = "see rows"
        if ("gyro", 10000.0) in by and ("accel", 10000.0) in by:
            g, a = by[("gyro", 10000.0)], by[("accel", 10000.0)]
            trend = g["attitude_rad"] > a["attitude_rad"]
            ours = (f"1 % scale-factor uncertainty, worst of the draws: attitude error gyro {g['attitude_rad']:.3g} "
                    f"rad, accelerometer {a['attitude_rad']:.3g} rad; max ‖δr‖ gyro {g['position_m']:.3g} m, "
                    f"accelerometer {a['position_m']:.3g} m")
        why = ("the source: accelerometer parameters matter less than gyro parameters because the attitude is "
               "never corrected while position and velocity are, by the GNSS; the trend is therefore judged on "
               "the attitude error, which the gyro scale factor drives (the spin and turn at the end of the "
               "mission turn it into an angle error). On the position the order is the other way round: a 1 % "
               "accelerometer scale factor on several g of thrust dominates before the first fix, after which "
               "the GNSS holds both near its noise. The draws are uniform inside the uncertainty (one per seed: "
               "--draws N).")
        if window_note:
            why += " " + window_note + "."
        found.append(_finding("calibration: gyro vs accelerometer scale factor (1 % and 10 ppm)",
                              "accelerometer parameters matter less than gyro parameters", ours, trend, None,
                              why, rows))

    for family, label, unit in (("temperature_error", "temperature error", "degC"),
                                ("random_walk", "gyro random error", "deg/h"),
                                ("hybridisation", "hybridisation variants", ""),
                                ("gnss_interval", "GNSS fix interval", "s")):
        rows = [{"case": n, "value": c["value"], "claim": c["claim"],
                 **{f"{key}_{seg}": _seg(r, seg, key) for seg in (BEFORE_FIX, BEFORE_VU, CRUISE, WHOLE)
                    for key in ("position", "velocity")},
                 "attitude_rad": max(_seg(r, WHOLE, a) for a in ("roll", "pitch", "yaw"))}
                for n, c, r in _family(results, table, family)]
        if not rows:
            continue
        if family == "gnss_interval":
            segment = CRUISE if all(x[f"position_{CRUISE}"] is not None for x in rows) else WHOLE
            cruise = [x[f"position_{segment}"] for x in rows]
            trend = _increasing(cruise)
            if trend is not None and len(rows) == 3:
                # 0.5 and 0.33 Hz alike, clearly worse than 1 Hz
                trend = (cruise[1] > 1.5 * cruise[0] and cruise[2] > 1.5 * cruise[0]
                         and abs(cruise[2] - cruise[1]) < abs(cruise[1] - cruise[0]))
            why = (f"fix interval 1, 2, 3 s; compared on the maxima over {segment} (390–3345 s when the run "
                   "reaches it); agreement needs 2 s and 3 s both > 1.5 × the 1 s figure and closer to each "
                   "other than to it. " + GNSS_NOTE + ": with noisy fixes the error between fixes is the "
                   "GNSS noise more than the INS drift, which weakens the rate's effect.")
            if window_note:
                why += " " + window_note + "."
            found.append(_finding("GNSS rate", "0.5 and 0.33 Hz are alike and clearly worse than 1 Hz",
                                  "see rows", trend, None, why, rows))
            continue
        trend = None
        if family in ("temperature_error", "random_walk"):
            trend = _increasing([x["attitude_rad"] for x in rows])
        found.append(_finding(label, "no figure in DESIGN §8 (the source ran the test; §8 gives no result)",
                              "see rows", None, None,
                              ("ours only, nothing to compare with"
                               + ("" if trend is None else f"; our attitude error {'grows' if trend else 'does not grow'}"
                                  f" with the {label}") + ("; " + window_note if window_note else "") + "."), rows))

    for name, case, r in _family(results, table, "replay"):
        rows = [{"case": name, "segment": seg, "start_s": m["start"], "end_s": m["end"], "position_m": m["position"],
                 "velocity_m_s": m["velocity"], "attitude_rad": max(m[a] for a in ("roll", "pitch", "yaw"))}
                for seg, m in r["segments"].items()]
        whole = r["segments"].get(WHOLE, {})
        end = r["final"]["time"]
        bounds = case.get("spline_error_bounds", {})
        why = ("DESIGN §4/§8 give no figure: the source only says that it validated the INS on 10 Hz recorded "
               "flight data of a high-inclination (i ≈ 79°), low-eccentricity orbit, replayed with cubic "
               "splines. Ours replays a recorded orbit of our own making (scenarios/validation/generate.py: "
               "i = 79°, e = 0.01, perigee 600 km, J2..J4, solve_ivp DOP853 — independent of the chain) "
               "through the whole chain: the Trajectory's velocity is the cubic spline of the CSV's, its "
               "position the spline's integral, its acceleration (hence the specific force the ISA measures, "
               "≈ 0 in orbit) the spline's derivative, its attitude the velocity frame. With ideal sensors and free "
               "navigation with J4 in the algorithm nothing else enters, so the errors are the INS "
               "algorithm's own on replayed truth: a spline or time-tag fault, or a gravity model that "
               "differs from the recording's, would show far above them.")
        if bounds:
            why += (f" The splines' truncation bound (trajectory_fmu/replay.py, h = {bounds['h_s']:g} s) is "
                    f"{bounds['position_m']:.1g} m, {bounds['velocity_m_s']:.1g} m/s and "
                    f"{bounds['acceleration_m_s2']:.1g} m/s² in the acceleration; the CSV's rounding "
                    f"(±{bounds['rounding_position_m']:g} m, ±{bounds['rounding_velocity_m_s']:g} m/s) "
                    "dominates it")
            if whole:
                ratio_r = whole["position"] / (3 ** 0.5 * bounds["rounding_position_m"])
                ratio_v = whole["velocity"] / (3 ** 0.5 * bounds["rounding_velocity_m_s"])
                why += (f"; our max ‖δr‖, ‖δv‖ are {ratio_r:.3g} and {ratio_v:.3g} times the rounding's norm"
                        + ("" if min(ratio_r, ratio_v) > 3 else " (in a short window the INS errors have not "
                           "grown above it yet)"))
            why += "."
        why += (" The INS errors grow with the algorithm's second-order (trapezoidal) integration of gravity and "
                "velocity, ∝ 1/f² (at 60 s: 4.4e-6, 1.1e-6, 3.2e-7 m at 100, 200, 400 Hz). The default GNSS "
                "outage and velocity-update epochs do not act (free navigation).")
        if case.get("stop_time") is not None and end < case["stop_time"]:
            why += f" The run stopped at {end:g} s, not at the end of the recording ({case['stop_time']:g} s)."
        found.append(_finding("replay of a recorded orbit (i ≈ 79°)",
                              "validated on 10 Hz recorded flight data of an i ≈ 79°, low-eccentricity orbit "
                              "(cubic splines); no figure in DESIGN §8",
                              (f"max ‖δr‖ {whole['position']:.3g} m, max ‖δv‖ {whole['velocity']:.3g} m/s over "
                               f"0–{end:g} s" if whole else "not run"),
                              None, None, why, rows))
    return found


# -- report ------------------------------------------------------------------------------
def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}={_fmt(v)}" for k, v in value.items())
    return str(value)


def markdown(report: dict) -> str:
    lines = ["# Validation against the source (DESIGN §8)", "",
             f"Cases run: {len(report['cases'])}; window: "
             + ("whole mission" if report["stop_time"] is None else f"0–{report['stop_time']:g} s")
             + f"; draws per case: {report['draws']}; extra parameters: {_fmt(report['overrides']) or '—'}.", "",
             "Magnitudes agree when ours is within a factor "
             f"{FACTOR:g} of the source's; '—' means not measurable from what was run.", "",
             "## Findings", "", "| finding | source | ours | trend agrees | magnitude agrees |", "|---|---|---|---|---|"]
    for f in report["findings"]:
        lines.append(f"| {f['name']} | {f['source']} | {f['ours']} | {_fmt(f['trend_agrees'])} | "
                     f"{_fmt(f['magnitude_agrees'])} |")
    for f in report["findings"]:
        lines += ["", f"### {f['name']}", "", f"Why: {f['why']}", ""]
        if f["rows"]:
            keys = list(f["rows"][0])
            lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
            lines += ["| " + " | ".join(_fmt(row.get(k)) for k in keys) + " |" for row in f["rows"]]
    lines += ["", "## Segment maxima per case", "",
              "| case | segment | start | end | max ‖δr‖ [m] | max ‖δv‖ [m/s] | roll | pitch | yaw [rad] |",
              "|---|---|---|---|---|---|---|---|---|"]
    for name, r in report["cases"].items():
        for seg, m in r["segments"].items():
            lines.append(f"| {name} | {seg} | {m['start']:.4g} | {m['end']:.4g} | {m['position']:.4g} | "
                         f"{m['velocity']:.4g} | {m['roll']:.3g} | {m['pitch']:.3g} | {m['yaw']:.3g} |")
    return "\n".join(lines) + "\n"


def run_cases(names: list[str] | None = None, stop_time: float | None = None, out: Path | None = None,
              fmus: Path | None = None, overrides: dict | None = None, draws: int = 1,
              folder: Path = CASES, progress=None, checkpoints: Path | None = None) -> dict:
    """Run the cases (names or families; None → all) and write ``validation.md`` and
    ``validation.json`` into ``out`` (if given); returns the report.

    Each case's result is also written to ``checkpoints`` (default ``out/cases``) as soon
    as it is done, and a case found there with the same window, draws and parameters is
    not run again: a run that was stopped resumes where it was (delete the folder after
    changing the code)."""
    table = load_cases(folder)
    chosen = select(names, table)
    if checkpoints is None and out is not None:
        checkpoints = Path(out) / "cases"
    settings = {"stop_time": stop_time, "draws": draws, "overrides": overrides or {}}
    results = {}
    for name in chosen:
        saved = None if checkpoints is None else Path(checkpoints) / f"{name}.json"
        if saved is not None and saved.is_file():
            kept = json.loads(saved.read_text())
            if kept["settings"] == json.loads(json.dumps(settings, default=_json)):
                results[name] = kept["result"]
                if progress:
                    progress(f"{name}: kept from {saved}")
                continue
        results[name] = run_case(name, draws=draws, progress=progress, stop_time=stop_time, fmus=fmus,
                                 overrides=overrides, folder=folder)
        if saved is not None:
            saved.parent.mkdir(parents=True, exist_ok=True)
            record = {"settings": settings, "result": results[name]}
            atomic_write(saved, lambda stream, record=record: json.dump(record, stream, indent=1, default=_json))
    window = None if stop_time is None else float(stop_time)
    report = {"stop_time": window, "draws": draws, "overrides": overrides or {},
              "cases": {n: {"claim": table[n]["claim"], "family": table[n]["family"], **results[n]}
                        for n in chosen},
              "findings": compare(results, table, window)}
    if out is not None:
        write(report, out)
    return report


def run_in_jobs(names: list[str], jobs: int, argv: list[str], out: Path, folder: Path = CASES) -> dict:
    """The cases split over ``jobs`` processes (``python -m insfmu.study.validation_report`` with
    the same options ``argv`` on a share of the cases, balanced by INS rate), then ONE
    report of all of them in ``out``."""
    table = load_cases(folder)
    groups: list[list[str]] = [[] for _ in range(jobs)]
    load = [0.0] * jobs
    for name in sorted(names, key=lambda n: -(table[n].get("rate_hz") or 200)):
        k = load.index(min(load))
        groups[k].append(name)
        load[k] += table[name].get("rate_hz") or 200
    parts = [Path(out) / f"part_{k}" for k in range(jobs)]
    children = [subprocess.Popen([sys.executable, "-m", "insfmu.study.validation_report", *argv, "--jobs", "1",
                                  "--out", str(part), "--checkpoints", str(Path(out) / "cases"), "--cases", *group])
                for group, part in zip(groups, parts) if group]
    codes = [child.wait() for child in children]
    lost = [f"{', '.join(g)} (exit code {code})" for g, code in zip([g for g in groups if g], codes) if code]
    if lost:
        raise RuntimeError(f"validation worker(s) failed, their output is above: {'; '.join(lost)}. The cases "
                           f"they finished are kept in {Path(out) / 'cases'}: the same command again runs only "
                           f"the others")
    reports = [json.loads((part / "validation.json").read_text()) for part, g in zip(parts, groups) if g]
    cases = {n: c for r in reports for n, c in r["cases"].items()}
    report = {**reports[0], "cases": {n: cases[n] for n in names}}
    report["findings"] = compare(report["cases"], table, report["stop_time"])
    write(report, out)
    for part in parts:
        shutil.rmtree(part, ignore_errors=True)
    return report


def write(report: dict, out: Path) -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "validation.json", lambda stream: json.dump(report, stream, indent=1, default=_json))
    atomic_write(out / "validation.md", lambda stream: stream.write(markdown(report)))


def rerender(out: Path, folder: Path = CASES) -> dict:
    """Recompute the findings of ``out/validation.json`` (runs kept) and rewrite both files."""
    report = json.loads((Path(out) / "validation.json").read_text())
    report["findings"] = compare(report["cases"], load_cases(folder), report["stop_time"])
    write(report, out)
    return report


def _json(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(type(value))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m insfmu.study.validation_report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--stop-time", type=float, default=None, help="run each case on [0, T] only")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "validation")
    parser.add_argument("--cases", nargs="*", default=None, help="case or family names (default: all)")
    parser.add_argument("--fmus", type=Path, default=None, help="take the FMUs from this folder")
    parser.add_argument("--draws", type=int, default=1, help="runs per case with seeds seed, seed+1, …")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="Component.param=value",
                        help="extra parameter for every case")
    parser.add_argument("--jobs", type=int, default=1, help="processes to share the cases (default 1)")
    parser.add_argument("--checkpoints", type=Path, default=None,
                        help="folder of the finished cases' results (default OUT/cases): kept cases are not rerun")
    parser.add_argument("--rerender", action="store_true",
                        help="run nothing: recompute the findings of OUT/validation.json and rewrite the report")
    args = parser.parse_args(argv)
    try:
        if args.rerender:
            check_outcome(args.out, "validation")
            with OutputFolder(args.out, "validation runner --rerender", clear=(".*.tmp",)) as folder:
                rerender(args.out)
                folder.done()
            print(f"rewrote {args.out / 'validation.md'} and {args.out / 'validation.json'}")
            return 0
        chosen, overrides = _settings(args)
        with OutputFolder(args.out, f"validation runner {' '.join(args.cases or ['(all cases)'])}") as folder:
            if args.jobs > 1:
                report = run_in_jobs(chosen, args.jobs, argv_of(args), args.out)
            else:
                report = run_cases(args.cases, args.stop_time, args.out, args.fmus, overrides or None, args.draws,
                                   progress=lambda text: print(text, flush=True), checkpoints=args.checkpoints)
            folder.done()
    except ValueError as error:  # bad input, an output folder that cannot be used (OutputError)
        print(f"error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a worker failed: the folder is marked failed
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # the batch engine has no FMU: safe to stop anywhere; the folder is marked failed
        print(f"error: interrupted; the finished cases are kept in {args.out / 'cases'}", file=sys.stderr)
        return 130
    for f in report["findings"]:
        print(f"{f['name']}: trend {_fmt(f['trend_agrees'])}, magnitude {_fmt(f['magnitude_agrees'])}")
    print(f"wrote {args.out / 'validation.md'} and {args.out / 'validation.json'}")
    return 0


def _settings(args) -> tuple[list[str], dict[str, dict]]:
    """The cases and extra parameters of ``args``, checked (ValueError: what is wrong)."""
    chosen = select(args.cases, load_cases())
    overrides: dict[str, dict] = {}
    reference = ssp.load(CASES / chosen[0]) if args.sets else None
    for text in args.sets:
        component, parameter, value = ssp.parse_override(reference, text)
        overrides.setdefault(component, {})[parameter] = value
    if args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs}: give at least 1")
    return chosen, overrides


def argv_of(args) -> list[str]:
    """The options of ``args`` a worker of :func:`run_in_jobs` repeats (not the cases, out, jobs)."""
    argv = ["--draws", str(args.draws)]
    if args.stop_time is not None:
        argv += ["--stop-time", repr(args.stop_time)]
    if args.fmus is not None:
        argv += ["--fmus", str(args.fmus)]
    for text in args.sets:
        argv += ["--set", text]
    return argv


def entry() -> None:
    """``main``, then :func:`insfmu.cosim.interrupts.leave` (no interpreter finalisation: see there)."""
    leave(main())


if __name__ == "__main__":
    entry()
