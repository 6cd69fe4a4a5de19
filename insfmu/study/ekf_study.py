"""The error-state filter on the mission, over Monte Carlo runs of the batch engine (issue 18):
its consistency (NEES, NIS against their χ² bounds, per mission phase), the filter against the
uncoupled design on the same seeds, the gyro-bias sensitivity of the attitude error, and what
the covariance says is observable in each phase.

``python -m insfmu.study.ekf_study [--runs 50] [--out results/ekf]`` runs ``scenarios/aldebaran-ekf``
(the StrapdownEkf) and ``scenarios/aldebaran`` (the Strapdown's uncoupled design: position update
at every fix, velocity update every 4 fixes after 137 s) on the same run seeds S + k, the runs
split over two processes (the lanes of a batch do not depend on how they are grouped,
``tests/test_batch.py``), and the filter once more with the ISA's quantisers off and the filter told
so (:data:`DESIGNS`: a check of what its NEES owes to its model of the quantisation residues); writes ``ekf.md``, ``ekf.json``
and the figures into ``--out``, each design's figures into ``figures.pickle`` there (``--designs``
runs some again, none rewrites the report; its time: BENCHMARKS.md).

**What is measured** (:class:`FilterObserver`, an observer of :func:`insfmu.cosim.batch.run_lanes`
recording every 0.1 s, the GNSS arrival grid):

* the **NEES** of the navigation states at every covariance epoch (each fix's arrival, and every
  half ``history_duration`` in the GNSS gap): ε = eᵀ P₉⁻¹ e with e = (ψ, δv, δr) the true
  error state and P₉ its 9×9 block of the navigation's error covariance, the filter's P, whose ψ and
  δv hold the quantisation residues' share (:meth:`nav_fmu.ekf.ErrorStateFilter.navigation_covariance`;
  the residues x_g, x_a are consider states after the 27) (Bar-Shalom, Li & Kirubarajan 2001,
  *Estimation with Applications to Tracking and Navigation*, §5.4.2). The truth is the
  Trajectory's: δv = v̂ − v, δr = r̂ − r (ECI) and ψ from Ĉ_ib C_bi = I + [ψ×]
  (:func:`attitude_error_i`, the filter's definition, :mod:`nav_fmu.ekf_reference`). The bias and
  scale-factor states are left out: their truth is only the drawn calibration coefficients, not the
  temperature-dependent residual the filter sees. With N runs, N ε̄ ~ χ²(9 N) for a consistent
  filter: ε̄ within [χ²₀.₀₂₅(9N), χ²₀.₉₇₅(9N)] / N at 95 % (§5.4.2, the "average NEES");
* the NEES **by part** (:data:`PARTS`, 3 degrees of freedom each, bounds χ²(3N)/N): ψ, δv and δr
  against their 3×3 blocks, which says which state a failing NEES owes; and, as a diagnostic,
  the gyro bias b̂_g − b_g against the filter's block, b_g the drawn calibration residual (true
  minus calibrated coefficient, the temperature terms left out: the quantisers-off run shows
  them small, its gyro-bias part stays near 3);
* the attitude NEES **per body axis** (:func:`body_axis_nees`, 1 degree of freedom each, bounds
  χ²(N)/N): ψ and its block turned into the navigation's body axes, with the median over the runs
  beside the mean (χ²(1)'s median is 0.455): where an axis's errors are not Gaussian over the runs
  (a quantiser that counts in a few runs only, its LSB a jump of the error there) the mean is a
  few runs' and the median the typical run's;
* the **NIS** of each fix, zᵀ S⁻¹ z (6 degrees of freedom), its N-run average against
  [χ²₀.₀₂₅(6N), χ²₀.₉₇₅(6N)] / N;
* per phase (:data:`insfmu.study.report.PHASES`): the mean over the phase's epochs of the N-run
  average, and the fraction of its epochs inside the bounds (95 % expected);
* the covariance at every epoch: symmetric (bit for bit) and positive definite (the smallest
  eigenvalue of its correlation matrix D^-½ P D^-½, D = diag P, above zero; over the states of
  nonzero variance: a residue is exactly zero before it moves, and without a quantiser);
* at the comparison epochs (:data:`EPOCHS`): the attitude error (roll, pitch, yaw: the rotation from
  the true to the navigation body axes, :func:`insfmu.study.analysis.navigation_errors`), the velocity
  error, and the largest attitude-rate error after the first fix;
* each run's residual gyro bias, the drawn true coefficient minus the calibrated one
  (:attr:`imu_fmu.imu_sensor.ImuSensorBlock.true_gyro`), for the sensitivity: the least-squares
  3×3 matrix ∂θ/∂b_g of the attitude error at payload release on it over the runs (its spectral norm
  in ° per °/h), with the scatter as the figure;
* **observability**: σ at the end of each phase over σ at its start, per state group (the largest
  and smallest over the three axes; run 0's covariance, alike in all runs to the nav state's
  spread): a state the phase's measurements reach falls, one they do not keeps its σ or grows.

Public: :data:`EPOCHS`, :func:`attitude_error_i`, :func:`nees`, :func:`chi2_bounds`,
:class:`FilterObserver`, :func:`run_design`, :func:`summarise`, :func:`write`, :func:`main`.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pickle
from concurrent.futures import ProcessPoolExecutor
from fractions import Fraction
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from insfmu.cosim import ssp
from insfmu.cosim.batch import Lanes, run_lanes, run_seeds
from insfmu.physics.attitude import quat_to_dcm
from insfmu.study import analysis
from insfmu.study.report import mission_phases
from nav_fmu.ekf import ESTIMATED    # the estimated states; the quantisation residues after them: consider states

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = {"ekf": ROOT / "scenarios" / "aldebaran-ekf", "uncoupled": ROOT / "scenarios" / "aldebaran"}
#: the designs run: (scenario, parameter overrides). "ekf, no quantisation" (a check, for the NEES and NIS only):
#: the ISA's quantisers off and the filter told so (its LSBs zero: its residue states stay zero), its
#: residues' priors zero (no residue to draw)
DESIGNS = {"ekf": ("ekf", {}), "uncoupled": ("uncoupled", {}),
           "ekf, no quantisation": ("ekf", {"ImuSensor": {"gyro_lsb_rad": 0.0, "accel_lsb_m_s": 0.0},
                                            "Strapdown": {"ekf_gyro_lsb": 0.0, "ekf_speed_lsb": 0.0,
                                                          "ekf_initial_gyro_residue_sigma": 0.0,
                                                          "ekf_initial_speed_residue_sigma": 0.0}})}
DEG = math.pi / 180.0
DEG_H = DEG / 3600.0
#: the comparison epochs [s] (DESIGN §4): end of the circularisation (velocity), payload released
#: (3355–3365 s: its end, the start of the turn), end of the 180° turn
EPOCHS = {"circularisation": 3355.0, "payload release": 3365.0, "end of turn": 3390.0}
#: the recording interval [s]: the GNSS arrivals (fix epochs + 0.1 s latency) lie on it
RECORD = Fraction(1, 10)
#: the state groups of the observability table: (label, first index in nav_fmu.ekf.STATES)
GROUPS = (("attitude ψ (ECI)", 0), ("velocity δv (ECI)", 3), ("position δr (ECI)", 6),
          ("accelerometer bias", 9), ("gyro bias", 12), ("accelerometer scale factor", 15),
          ("gyro scale factor", 18), ("GNSS position error", 21), ("GNSS velocity error", 24))
TOLERANCE = 1e-9
#: the NEES by part, 3 degrees of freedom each: the navigation's three (their blocks of the navigation's error
#: covariance) and the gyro bias, b̂_g − (b_g − b̂_g,calibrated) against P's block (which state the others owe)
PARTS = ("attitude ψ", "velocity δv", "position δr", "gyro bias")
#: the attitude NEES per navigation body axis, one degree of freedom each (:func:`body_axis_nees`): x along
#: the velocity, z along the orbit's normal (trajectory_fmu/aldebaran.py), the axis the ascent turns about
BODY_AXES = ("body x", "body y", "body z")


def attitude_error_i(q_bi_nav: np.ndarray, q_bi: np.ndarray) -> np.ndarray:
    """ψ (..., 3) of the filter's error state, Ĉ_ib = (I + [ψ×]) C_ib (:mod:`nav_fmu.ekf_reference`):
    the axial vector of the antisymmetric part of Ĉ_ib C_bi (exact to O(|ψ|³))."""
    m = np.swapaxes(quat_to_dcm(q_bi_nav), -1, -2) @ quat_to_dcm(q_bi)
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
                          axis=-1)


def nees(error: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """eᵀ P⁻¹ e of each run, ``error`` (N, k), ``covariance`` (N, k, k)."""
    return np.einsum("ni,ni->n", error, np.linalg.solve(covariance, error[..., None])[..., 0])


def body_axis_nees(psi_i: np.ndarray, covariance_i: np.ndarray, q_bi_nav: np.ndarray) -> np.ndarray:
    """ψ_b,j² / P_b,jj per run and navigation body axis j (N, 3), one degree of freedom each: the
    attitude error ψ_b = Ĉ_bi ψ and its covariance Ĉ_bi P_ψψ Ĉ_ib turned into the navigation's body
    axes (``psi_i`` (N, 3), ``covariance_i`` (N, 3, 3) ECI, ``q_bi_nav`` the navigation's attitude)."""
    c_bi = quat_to_dcm(q_bi_nav)
    psi_b = np.einsum("nij,nj->ni", c_bi, psi_i)
    variance_b = np.einsum("nij,njk,nik->ni", c_bi, covariance_i, c_bi)
    return psi_b ** 2 / variance_b


def chi2_bounds(dof: int, runs: int, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` bounds of the N-run average of a χ²(dof) statistic: χ²(dof·N) / N."""
    tail = (1.0 - level) / 2.0
    return float(chi2.ppf(tail, dof * runs) / runs), float(chi2.ppf(1.0 - tail, dof * runs) / runs)


class FilterObserver:
    """Records what the module docstring lists, from the batch's lanes (the navigation block's
    filter for the covariance: the batch engine steps the same block as the FMU)."""

    def __init__(self, truth: str = "Trajectory", nav: str = "Strapdown", sensor: str = "ImuSensor"):
        self.truth, self.nav, self.sensor = truth, nav, sensor
        self.epoch_t, self.nees, self.fix_t, self.nis = [], [], [], []
        self.sigma = []
        self.min_correlation_eigenvalue = math.inf
        self.symmetric = True
        self.at: dict[str, dict[str, np.ndarray]] = {}
        self.rate_max = None
        self.gyro_bias = None
        self._fixes = None
        self._first_fix = math.inf
        self.nees_parts = []
        self.attitude_axes = []

    def record(self, row: int, time: float, lanes: Lanes) -> None:
        nav = lanes.blocks[self.nav].instance.block
        if row == 0:
            imu = lanes.blocks[self.sensor].instance.block
            bias = imu.true_gyro.get("bias") - imu.calibrated_gyro.get("bias")
            self.gyro_bias = np.broadcast_to(bias[..., 0], (lanes.runs, 3)).copy()
        truth = {name: lanes.output(self.truth, name) for name in analysis.OUTPUTS}
        estimate = {name: lanes.output(self.nav, name) for name in analysis.OUTPUTS}
        e = analysis.navigation_errors(truth, estimate)
        used = np.asarray(nav.hybridisation.fixes_used)
        if self._fixes is not None and np.any(used > self._fixes):
            self._first_fix = min(self._first_fix, time)
        if time > self._first_fix + TOLERANCE:
            rate = np.abs(e.rate_b)
            self.rate_max = rate if self.rate_max is None else np.maximum(self.rate_max, rate)
        for name, epoch in EPOCHS.items():
            if abs(time - epoch) < TOLERANCE:
                self.at[name] = {"attitude_b": e.attitude_b.copy(), "velocity_i": e.velocity_i.copy()}
        f = nav.hybridisation
        if hasattr(f, "P") and abs(f.t_covariance - time) < TOLERANCE:
            P = f.P
            self.symmetric &= bool(np.array_equal(P, np.swapaxes(P, 1, 2)))
            known = np.all(np.diagonal(P, axis1=1, axis2=2) > 0.0, axis=0)   # a residue still 0 (r_0, or no LSB)
            Pk = P[:, known][:, :, known]
            d = 1.0 / np.sqrt(np.diagonal(Pk, axis1=1, axis2=2))
            self.min_correlation_eigenvalue = min(self.min_correlation_eigenvalue, float(
                np.linalg.eigvalsh(Pk * d[:, :, None] * d[:, None, :]).min()))
            error = np.concatenate([attitude_error_i(estimate["q_bi"], truth["q_bi"]), e.velocity_i, e.position_i],
                                   axis=-1)
            self.epoch_t.append(time)
            C = f.navigation_covariance()
            self.nees.append(nees(error, C[:, :9, :9]))
            bias_error = f.gyro_bias_b - self.gyro_bias
            self.nees_parts.append([nees(error[:, k:k + 3], C[:, k:k + 3, k:k + 3]) for k in (0, 3, 6)]
                                   + [nees(bias_error, P[:, 12:15, 12:15])])
            self.attitude_axes.append(body_axis_nees(error[:, :3], C[:, :3, :3], estimate["q_bi"]))
            self.sigma.append(np.sqrt(np.diagonal(P[0])))
            new = used > self._fixes if self._fixes is not None else np.zeros(lanes.runs, bool)
            if new.any():   # the NIS of the runs whose fix this was (NaN: a run without)
                self.fix_t.append(time)
                self.nis.append(np.where(new, f.nis, np.nan))
        self._fixes = used.copy()

    def figures(self) -> dict:
        """What :func:`summarise` needs, as arrays (picklable)."""
        return {"epoch_t": np.array(self.epoch_t), "nees": np.array(self.nees), "fix_t": np.array(self.fix_t),
                "nees_parts": np.array(self.nees_parts).reshape(len(self.epoch_t), len(PARTS), -1)
                if self.nees_parts else np.zeros((0, len(PARTS), 0)),
                "attitude_axes": np.array(self.attitude_axes) if self.attitude_axes else np.zeros((0, 0, 3)),
                "nis": np.array(self.nis), "sigma": np.array(self.sigma), "gyro_bias": self.gyro_bias,
                "rate_max": self.rate_max, "at": self.at, "symmetric": self.symmetric,
                "min_correlation_eigenvalue": self.min_correlation_eigenvalue}


def _scenario(design: str, stop_time: float | None):
    scenario, overrides = DESIGNS[design]
    sc = ssp.load(SCENARIOS[scenario]).with_parameters(overrides)
    return dataclasses.replace(sc, output_interval=RECORD,
                               stop_time=sc.stop_time if stop_time is None else Fraction(stop_time))


def run_design(design: str, seeds: list[int], stop_time: float | None = None) -> dict:
    """:class:`FilterObserver` figures of the ``design`` (:data:`DESIGNS`) over the run seeds."""
    observer = FilterObserver()
    timings = run_lanes(_scenario(design, stop_time), seeds, [observer])
    return {**observer.figures(), "wall_time": timings["wall_time"], "seeds": list(seeds)}


def _join(parts: list[dict]) -> dict:
    """The figures of lane groups run apart, in seed order (the epochs are alike)."""
    first = parts[0]
    joined = dict(first)
    for key in ("nees", "nis"):
        joined[key] = np.concatenate([p[key] for p in parts], axis=1) if first[key].size else first[key]
    joined["nees_parts"] = np.concatenate([p["nees_parts"] for p in parts], axis=2)
    joined["attitude_axes"] = np.concatenate([p["attitude_axes"] for p in parts], axis=1)
    for key in ("gyro_bias", "rate_max"):
        joined[key] = np.concatenate([p[key] for p in parts], axis=0)
    joined["at"] = {name: {k: np.concatenate([p["at"][name][k] for p in parts]) for k in first["at"][name]}
                    for name in first["at"]}
    joined["symmetric"] = all(p["symmetric"] for p in parts)
    joined["min_correlation_eigenvalue"] = min(p["min_correlation_eigenvalue"] for p in parts)
    joined["wall_time"] = sum(p["wall_time"] for p in parts)
    joined["seeds"] = [s for p in parts for s in p["seeds"]]
    return joined


def _phases() -> list[tuple[str, float, float]]:
    return mission_phases({})


def _per_phase(t: np.ndarray, average: np.ndarray, bounds: tuple[float, float]) -> list[dict]:
    rows = []
    for label, start, end in _phases():
        inside = (t > start + TOLERANCE) & (t <= end + TOLERANCE)
        if not inside.any():
            continue
        a = average[inside]
        rows.append({"phase": label, "start": start, "end": end, "epochs": int(inside.sum()),
                     "mean": float(a.mean()), "within": bool(bounds[0] <= a.mean() <= bounds[1]),
                     "fraction_in_bounds": float(np.mean((a >= bounds[0]) & (a <= bounds[1])))})
    return rows


def sensitivity(gyro_bias: np.ndarray, attitude_b: np.ndarray, resamples: int = 400) -> tuple[np.ndarray, float,
                                                                                              tuple[float, float]]:
    """The least-squares ∂θ/∂b_g (3×3, in the units of θ per unit of b_g) of θ = A b_g + c over the
    runs, its spectral norm, and that norm's 5–95 % interval over ``resamples`` bootstrap
    resamples of the runs (Efron & Tibshirani 1993, ch. 13; a fixed seed: deterministic)."""
    def fit(rows):
        X = np.column_stack([gyro_bias[rows], np.ones(len(rows))])
        coefficients, *_ = np.linalg.lstsq(X, attitude_b[rows], rcond=None)
        return coefficients[:3].T

    A = fit(np.arange(len(gyro_bias)))
    rng = np.random.default_rng(0)
    norms = [np.linalg.norm(fit(rng.integers(0, len(gyro_bias), len(gyro_bias))), 2) for _ in range(resamples)]
    return A, float(np.linalg.norm(A, 2)), (float(np.percentile(norms, 5)), float(np.percentile(norms, 95)))


def consistency(figures: dict) -> dict:
    """NEES and NIS per phase (:func:`_per_phase`) of a filter design's figures."""
    runs = len(figures["seeds"])
    nees_bounds, nis_bounds, part_bounds = chi2_bounds(9, runs), chi2_bounds(6, runs), chi2_bounds(3, runs)
    parts = figures["nees_parts"].mean(axis=2)
    t, axes = figures["epoch_t"], figures["attitude_axes"]
    axis_bounds = chi2_bounds(1, runs)
    per_axis = {}
    for j, name in enumerate(BODY_AXES):
        rows = _per_phase(t, axes[:, :, j].mean(axis=1), axis_bounds)
        for row in rows:          # the typical run: the median over the runs, averaged over the phase's epochs
            inside = (t > row["start"] + TOLERANCE) & (t <= row["end"] + TOLERANCE)
            row["median"] = float(np.median(axes[inside, :, j], axis=1).mean())
        per_axis[name] = rows
    return {"nees_bounds": nees_bounds, "nis_bounds": nis_bounds, "part_bounds": part_bounds,
            "axis_bounds": axis_bounds, "attitude_axes_per_phase": per_axis,
            "nees_parts_per_phase": {part: _per_phase(figures["epoch_t"], parts[:, k], part_bounds)
                                     for k, part in enumerate(PARTS)},
            "nees_per_phase": _per_phase(figures["epoch_t"], figures["nees"].mean(axis=1), nees_bounds),
            "nis_per_phase": _per_phase(figures["fix_t"], np.nanmean(figures["nis"], axis=1), nis_bounds)}


def summarise(ekf: dict, uncoupled: dict, unquantised: dict | None = None) -> dict:
    """The tables of the report from the designs' figures on the same seeds (``unquantised``: the
    filter with the ISA's quantisers off, for its NEES and NIS)."""
    runs = len(ekf["seeds"])
    comparison = {}
    for label, figures in (("error-state filter", ekf), ("uncoupled", uncoupled)):
        at = figures["at"]
        row = {}
        for epoch in ("payload release", "end of turn"):
            if epoch not in at:
                continue
            norm = np.linalg.norm(at[epoch]["attitude_b"], axis=-1) / DEG
            row[f"attitude error at {epoch} [deg]"] = (float(np.median(norm)), float(np.percentile(norm, 95)))
        if "circularisation" in at:
            speed = np.linalg.norm(at["circularisation"]["velocity_i"], axis=-1)
            row["velocity error at circularisation [m/s]"] = (float(np.median(speed)), float(np.percentile(speed, 95)))
        rate = np.linalg.norm(figures["rate_max"], axis=-1) / DEG
        row["max attitude-rate error after the first fix [deg/s]"] = (float(np.median(rate)),
                                                                      float(np.percentile(rate, 95)))
        if "payload release" in at:
            A, norm, interval = sensitivity(figures["gyro_bias"] / DEG_H, at["payload release"]["attitude_b"] / DEG)
            row["gyro-bias sensitivity at payload release [deg per deg/h]"] = (norm, None)
            row["sensitivity interval"] = interval
            row["sensitivity matrix"] = A.tolist()
        comparison[label] = row
    sigma, t = ekf["sigma"], ekf["epoch_t"]
    observability = []
    for label, start, end in _phases():
        first = int(np.searchsorted(t, start - TOLERANCE))
        last = int(np.searchsorted(t, end + TOLERANCE)) - 1
        if first >= len(t) or last <= first:
            continue
        ratio = sigma[last, :ESTIMATED] / sigma[first, :ESTIMATED]
        observability.append({"phase": label, "from": float(t[first]), "to": float(t[last]),
                              **{group: (float(ratio[k:k + 3].min()), float(ratio[k:k + 3].max()))
                                 for group, k in GROUPS}})
    return {"runs": runs, "seeds": [ekf["seeds"][0], ekf["seeds"][-1]], **consistency(ekf),
            "no_quantisation": None if unquantised is None else consistency(unquantised),
            "covariance_symmetric": ekf["symmetric"],
            "min_correlation_eigenvalue": ekf["min_correlation_eigenvalue"],
            "comparison": comparison, "observability": observability,
            "wall_time_s": {"ekf": ekf["wall_time"], "uncoupled": uncoupled["wall_time"]}}


def _figures(out: Path, ekf: dict, uncoupled: dict, summary: dict, unquantised: dict | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    runs = summary["runs"]
    for name, t, values, bounds, dof in (("nees", ekf["epoch_t"], ekf["nees"], summary["nees_bounds"], 9),
                                         ("nis", ekf["fix_t"], ekf["nis"], summary["nis_bounds"], 6)):
        figure, axes = plt.subplots(figsize=(10, 4))
        for label, start, end in _phases():
            axes.axvline(end, color="0.8", lw=0.8)
        axes.semilogy(t, np.nanmean(values, axis=1), ".", ms=2, label=f"average over {runs} runs")
        if unquantised is not None:
            axes.semilogy(unquantised["epoch_t" if name == "nees" else "fix_t"], np.nanmean(unquantised[name], axis=1),
                          ".", ms=2, label="the same, the ISA's quantisers off")
        for bound in bounds:
            axes.axhline(bound, color="C3", lw=1)
        axes.axhline(dof, color="k", lw=0.8, ls="--", label=f"{dof} (its expectation)")
        axes.set_xlabel("time [s]")
        axes.set_ylabel(name.upper())
        axes.set_title(f"{name.upper()} ({dof} dof) of the error-state filter, 95 % χ² bounds of the {runs}-run average")
        axes.legend(loc="upper right")
        figure.tight_layout()
        figure.savefig(out / f"{name}.png", dpi=110)
        plt.close(figure)
    if "payload release" not in ekf["at"]:
        return
    # the pair (attitude axis, gyro axis) of the uncoupled design's largest sensitivity, both designs
    row, column = np.unravel_index(np.argmax(np.abs(summary["comparison"]["uncoupled"]["sensitivity matrix"])), (3, 3))
    axis_names = ("roll", "pitch", "yaw")
    figure, axes = plt.subplots(figsize=(6.5, 4.5))
    for label, figures, colour in (("uncoupled", uncoupled, "C1"), ("error-state filter", ekf, "C0")):
        bias = figures["gyro_bias"][:, column] / DEG_H
        error = figures["at"]["payload release"]["attitude_b"][:, row] / DEG
        entry = summary["comparison"][label]["sensitivity matrix"][row][column]
        norm = summary["comparison"][label]["gyro-bias sensitivity at payload release [deg per deg/h]"][0]
        axes.plot(bias, error, "o", color=colour, ms=4,
                  label=f"{label}: ∂θ/∂b = {entry:.3f}, ‖∂θ/∂b_g‖ = {norm:.3f} ° per °/h")
        line = np.linspace(bias.min(), bias.max(), 2)
        axes.plot(line, np.mean(error) + entry * (line - np.mean(bias)), "-", color=colour, lw=1)
    axes.set_xlabel(f"residual gyro bias of the run, sensor axis {'xyz'[column]} [deg/h]")
    axes.set_ylabel(f"{axis_names[row]} error at payload release [deg]")
    axes.set_title(f"Gyro-bias sensitivity, {runs} runs, same seeds")
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "gyro_bias_sensitivity.png", dpi=110)
    plt.close(figure)


def _markdown(summary: dict) -> str:
    runs = summary["runs"]
    lines = [f"# The error-state filter on the Aldebaran mission ({runs} runs, seeds "
             f"{summary['seeds'][0]}–{summary['seeds'][1]})", "",
             "`python -m insfmu.study.ekf_study` (module docstring: what is measured and how).", "",
             "## Against the uncoupled design, same seeds (median / 95th percentile over the runs)", "",
             "| figure | error-state filter | uncoupled (position + velocity update) |", "|---|---|---|"]
    ekf, unc = summary["comparison"]["error-state filter"], summary["comparison"]["uncoupled"]
    for name in ekf:
        if name in ("sensitivity matrix", "sensitivity interval"):
            continue
        cells = []
        for row in (ekf, unc):
            median, high = row[name]
            if name.startswith("gyro-bias sensitivity"):
                low, up = row["sensitivity interval"]
                cells.append(f"{median:.3g} (5–95 %: {low:.3g}–{up:.3g})")
            else:
                cells.append(f"{median:.3g} / {high:.3g}")
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    lines += ["", "![gyro-bias sensitivity](gyro_bias_sensitivity.png)", ""]
    for name, dof in (("nees", 9), ("nis", 6)):
        low, high = summary[f"{name}_bounds"]
        other = summary.get("no_quantisation")
        lines += [f"## {name.upper()} ({dof} degrees of freedom), {runs}-run average, 95 % bounds "
                  f"[{low:.2f}, {high:.2f}]", "",
                  "| phase | epochs | mean of the average | within | epochs within the bounds |"
                  + (" quantisers off: mean | within | epochs within |" if other else ""),
                  "|---|---|---|---|---|" + ("---|---|---|" if other else "")]
        for k, row in enumerate(summary[f"{name}_per_phase"]):
            line = (f"| {row['phase']} ({row['start']:g}–{row['end']:g} s) | {row['epochs']} | {row['mean']:.2f} "
                    f"| {'yes' if row['within'] else 'no'} | {100 * row['fraction_in_bounds']:.0f} % |")
            if other:
                w = other[f"{name}_per_phase"][k]
                line += f" {w['mean']:.2f} | {'yes' if w['within'] else 'no'} | {100 * w['fraction_in_bounds']:.0f} % |"
            lines.append(line)
        lines += ["", f"![{name}]({name}.png)", ""]
    low, high = summary["part_bounds"]
    other = summary.get("no_quantisation")
    lines += [f"## NEES by part (3 degrees of freedom each), {runs}-run average, 95 % bounds [{low:.2f}, {high:.2f}]",
              "", "The navigation's parts against their blocks of the navigation's error covariance, the gyro bias "
              "b̂_g − b_g against the filter's (mean of the average per phase"
              + ("; in brackets the quantisers off" if other else "") + ").", "",
              "| phase | " + " | ".join(PARTS) + " |", "|---|" + "---|" * len(PARTS)]
    for k, row in enumerate(summary["nees_per_phase"]):
        cells = []
        for part in PARTS:
            cell = f"{summary['nees_parts_per_phase'][part][k]['mean']:.2f}"
            if other:
                cell += f" ({other['nees_parts_per_phase'][part][k]['mean']:.2f})"
            cells.append(cell)
        lines.append(f"| {row['phase']} ({row['start']:g}–{row['end']:g} s) | " + " | ".join(cells) + " |")
    low, high = summary["axis_bounds"]
    lines += ["", f"## Attitude NEES per body axis (1 degree of freedom each), {runs}-run average, 95 % bounds "
              f"[{low:.2f}, {high:.2f}]", "",
              "ψ in the navigation's body axes against its variance there (x along the velocity, z along the orbit's "
              "normal, the axis the ascent turns about): the mean of the average per phase, in brackets the median "
              f"over the runs (the typical run: χ²(1)'s median is {chi2.median(1):.3f})"
              + ("; after \"off\" the quantisers off" if other else "") + ".", "",
              "| phase | " + " | ".join(BODY_AXES) + " |", "|---|" + "---|" * len(BODY_AXES)]
    for k, row in enumerate(summary["nees_per_phase"]):
        cells = [" / off ".join(f"{source['attitude_axes_per_phase'][axis][k]['mean']:.2f} "
                                f"({source['attitude_axes_per_phase'][axis][k]['median']:.3f})"
                                for source in (summary, other) if source) for axis in BODY_AXES]
        lines.append(f"| {row['phase']} ({row['start']:g}–{row['end']:g} s) | " + " | ".join(cells) + " |")
    lines += ["", "## Observability: σ at the end of each phase / σ at its start (smallest–largest of the three axes)",
              "", "| phase | " + " | ".join(g for g, _ in GROUPS) + " |", "|---|" + "---|" * len(GROUPS)]
    for row in summary["observability"]:
        lines.append(f"| {row['phase']} ({row['from']:g}–{row['to']:g} s) | "
                     + " | ".join(f"{row[g][0]:.2f}–{row[g][1]:.2f}" for g, _ in GROUPS) + " |")
    lines += ["", f"Covariance over the mission: symmetric bit for bit at every epoch: {summary['covariance_symmetric']}; "
              f"smallest eigenvalue of its correlation matrix {summary['min_correlation_eigenvalue']:.3g} (> 0: "
              f"positive definite).", ""]
    return "\n".join(lines)


def write(out: Path, ekf: dict, uncoupled: dict, unquantised: dict | None = None) -> dict:
    """``ekf.json``, ``ekf.md`` and the figures into ``out``; the summary."""
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(ekf, uncoupled, unquantised)
    (out / "ekf.json").write_text(json.dumps(summary, indent=1))
    _figures(out, ekf, uncoupled, summary, unquantised)
    (out / "ekf.md").write_text(_markdown(summary))
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m insfmu.study.ekf_study", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--stop-time", type=float, default=None)
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "ekf")
    parser.add_argument("--designs", nargs="*", choices=list(DESIGNS), default=list(DESIGNS),
                        help="the designs to run (default all; none: the report again); the others' figures are "
                             "taken from OUT/figures.pickle, where each run's figures are kept")
    args = parser.parse_args(argv)
    if args.runs < 2 or args.workers < 1:
        parser.error(f"--runs {args.runs} --workers {args.workers}: give at least 2 runs and 1 worker")
    figures_file = args.out / "figures.pickle"
    figures = pickle.loads(figures_file.read_bytes()) if figures_file.is_file() else {}
    seeds = run_seeds(ssp.load(SCENARIOS["ekf"]).seed, args.runs)
    chunks = [list(c) for c in np.array_split(seeds, args.workers) if len(c)]
    with ProcessPoolExecutor(max(1, min(args.workers, len(args.designs) * len(chunks)))) as pool:
        futures = {design: [pool.submit(run_design, design, [int(s) for s in c], args.stop_time) for c in chunks]
                   for design in args.designs}
        figures.update({design: _join([f.result() for f in parts]) for design, parts in futures.items()})
    args.out.mkdir(parents=True, exist_ok=True)
    figures_file.write_bytes(pickle.dumps(figures))
    missing = [d for d in ("ekf", "uncoupled") if d not in figures]
    if missing:
        parser.error(f"no figures of {', '.join(missing)} in {figures_file}: run them (--designs)")
    summary = write(args.out, figures["ekf"], figures["uncoupled"], figures.get("ekf, no quantisation"))
    print(_markdown(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
