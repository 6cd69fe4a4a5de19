"""Vibration environment of the ISA: engine sinusoidal lines and random vibration.

Source §6.1.1: the launcher's vibrations come from the motor (narrow bands, each stage its
own, e.g. Minotaur IV's 10 Hz range) and from acoustics (random, beyond ~250 Hz, given as
an acceleration PSD envelope in the launcher manual). Both are *linear* accelerations
added to the specific force before the mount filter (:mod:`imu_fmu.mount`). Every term is
a sum of sinusoids, so its value and its exact integral are closed forms: the running
integral ν_b stays exact whatever the step.

**Sinusoidal lines** (String parameter ``vibration_sine_lines``): ``;``-separated lines of
five fields ``frequency_hz amplitude_g axis t_start_s t_end_s`` (axis x, y, z or 1, 2, 3;
amplitude in g peak), e.g. ``"55 0.5 x 5 55; 38 0.3 x 55 135"``. Each line is
A·sin(2πf t + φ) on its axis while t_start ≤ t < t_end, the phase φ drawn uniformly per
run from the seeded stream.

**Random vibration** (String ``vibration_psd``, ``;``-separated ``frequency_hz psd_g2_hz``
break points of a one-sided acceleration PSD, interpolated log-log as vibration specs
are, e.g. NASA GEVS ``"20 0.01; 80 0.04; 500 0.04; 2000 0.01"``, 6.8 g rms), on each of
the three axes independently while ``vibration_psd_start_s`` ≤ t < ``vibration_psd_end_s``.
It is synthesised as a sum of M sinusoids (``vibration_psd_lines``), the classical
random-phase multisine (Shinozuka & Jan 1972): the band [f_1, f_n] is cut into M bins of
width Δf, each gets one frequency drawn uniformly inside it, the amplitude
A_k = √(2·S(f_k)·Δf) and a uniform random phase, so that Σ A_k²/2 ≈ ∫S df (the rms
matches the PSD's area) and the spectrum follows S.

Public: :class:`VibrationEnvironment`, :func:`parse_sine_lines`, :func:`parse_psd`,
:func:`psd_at`, :func:`psd_area`.
"""
from __future__ import annotations

import math

import numpy as np

from imu_fmu.units import G0
from insfmu.numerics.random_streams import RandomStreams

_AXES = {"x": 0, "y": 1, "z": 2, "1": 0, "2": 1, "3": 2}


def _rows(text: str, fields: int, what: str, layout: str) -> list[list[str]]:
    rows = [row.split() for row in text.replace(",", " ").split(";") if row.strip()]
    for row in rows:
        if len(row) != fields:
            raise ValueError(f"mount parameter {what}={text!r}: the entry {' '.join(row)!r} has {len(row)} "
                             f"fields; each ';'-separated entry is '{layout}'")
    return rows


def _number(text: str, what: str, whole: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"mount parameter {what}={whole!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"mount parameter {what}={whole!r}: {text!r} is not finite")
    return value


def parse_sine_lines(text: str) -> list[tuple[float, float, int, float, float]]:
    """(frequency [Hz], amplitude [m/s²], axis 0..2, t_start, t_end) of each line."""
    layout = "frequency_hz amplitude_g axis t_start_s t_end_s"
    lines = []
    for row in _rows(text, 5, "vibration_sine_lines", layout):
        f, amplitude, start, end = (_number(row[k], "vibration_sine_lines", text) for k in (0, 1, 3, 4))
        if f <= 0 or amplitude < 0 or end < start:
            raise ValueError(f"mount parameter vibration_sine_lines={text!r}: in {' '.join(row)!r} the frequency must "
                             f"be > 0, the amplitude >= 0 and t_end >= t_start")
        if row[2].lower() not in _AXES:
            raise ValueError(f"mount parameter vibration_sine_lines={text!r}: axis {row[2]!r} is not x, y, z (or 1, 2, 3)")
        lines.append((f, amplitude * G0, _AXES[row[2].lower()], start, end))
    return lines


def parse_psd(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Break points (frequency [Hz], PSD [g²/Hz]) of a PSD table, increasing frequencies."""
    rows = _rows(text, 2, "vibration_psd", "frequency_hz psd_g2_hz")
    if not rows:
        return np.zeros(0), np.zeros(0)
    f = np.array([_number(r[0], "vibration_psd", text) for r in rows])
    s = np.array([_number(r[1], "vibration_psd", text) for r in rows])
    if len(f) < 2 or np.any(f <= 0) or np.any(np.diff(f) <= 0) or np.any(s <= 0):
        raise ValueError(f"mount parameter vibration_psd={text!r}: give at least two break points with "
                         f"increasing frequencies > 0 and PSD values > 0 (log-log interpolation)")
    return f, s


def psd_at(frequency: np.ndarray, table_f: np.ndarray, table_s: np.ndarray) -> np.ndarray:
    """S(f) [g²/Hz], log-log interpolation of the table (zero outside it)."""
    f = np.asarray(frequency, dtype=float)
    inside = (f >= table_f[0]) & (f <= table_f[-1])
    value = np.exp(np.interp(np.log(np.where(inside, f, table_f[0])), np.log(table_f), np.log(table_s)))
    return np.where(inside, value, 0.0)


def psd_area(table_f: np.ndarray, table_s: np.ndarray) -> float:
    """∫S df [g²] of the log-log interpolated table, exactly (power law per segment)."""
    area = 0.0
    for f0, f1, s0, s1 in zip(table_f[:-1], table_f[1:], table_s[:-1], table_s[1:]):
        slope = math.log(s1 / s0) / math.log(f1 / f0)
        area += s0 * f0 * math.log(f1 / f0) if abs(slope + 1) < 1e-12 else \
            s0 / (slope + 1) * (f1 * (f1 / f0) ** slope - f0)
    return area


class VibrationEnvironment:
    """The vibration of the module docstring for N runs: value and exact integral.

    Parameters
    ----------
    sine_lines, psd : str
        The String parameters (empty: none).
    psd_start, psd_end : float
        Window of the random vibration [s].
    psd_lines : int
        Number of sinusoids M of the random vibration.
    n_runs : int
    streams : RandomStreams with a ``vibration`` stream
    """

    def __init__(self, sine_lines: str, psd: str, psd_start: float, psd_end: float, psd_lines: int,
                 n_runs: int, streams: RandomStreams):
        lines = parse_sine_lines(sine_lines)
        table_f, table_s = parse_psd(psd)
        if psd_end < psd_start:
            raise ValueError(f"mount parameter vibration_psd_end_s={psd_end!r} must be >= vibration_psd_start_s="
                             f"{psd_start!r}")
        if len(table_f) and psd_lines < 1:
            raise ValueError(f"mount parameter vibration_psd_lines={psd_lines!r} must be >= 1")
        self.n_runs = n_runs
        # every component: frequency (N, K), amplitude (N, K), axis (K,), phase (N, K), window (K,) x2
        freq, amp, axis, start, end = [], [], [], [], []
        for f, a, ax, t0, t1 in lines:
            freq.append(np.full((n_runs, 1), f))
            amp.append(np.full((n_runs, 1), a))
            axis.append([ax])
            start.append([t0])
            end.append([t1])
        phases = [2 * np.pi * streams.unit("vibration", (len(lines),))] if lines else []
        self.psd_table = (table_f, table_s)
        if len(table_f):
            width = (table_f[-1] - table_f[0]) / psd_lines
            f = table_f[0] + width * (np.arange(psd_lines) + streams.unit("vibration", (psd_lines,)))  # (N, M)
            a = np.sqrt(2.0 * psd_at(f, table_f, table_s) * width) * G0
            for ax in range(3):
                freq.append(f)
                amp.append(a)
                axis.append([ax] * psd_lines)
                start.append([psd_start] * psd_lines)
                end.append([psd_end] * psd_lines)
            phases.append(2 * np.pi * streams.unit("vibration", (3 * psd_lines,)))
        self.active = bool(freq)
        if not self.active:
            return
        self.omega = 2 * np.pi * np.concatenate(freq, axis=1)  # (N, K)
        self.amplitude = np.concatenate(amp, axis=1)
        self.phase = np.concatenate(phases, axis=1)
        self.axis = np.concatenate([np.asarray(a) for a in axis])
        self.start = np.concatenate([np.asarray(s, float) for s in start])
        self.end = np.concatenate([np.asarray(e, float) for e in end])
        self.select = np.zeros((len(self.axis), 3))  # component → axis summation matrix
        self.select[np.arange(len(self.axis)), self.axis] = 1.0

    def value(self, t: float) -> np.ndarray:
        """Vibration acceleration at t, (N, 3) [m/s²]."""
        if not self.active:
            return np.zeros((self.n_runs, 3))
        on = (self.start <= t) & (t < self.end)
        terms = np.where(on, self.amplitude * np.sin(self.omega * t + self.phase), 0.0)
        return terms @ self.select

    def integral(self, t0: float, t1: float) -> np.ndarray:
        """∫ vibration dt over [t0, t1], exactly, (N, 3) [m/s]."""
        if not self.active:
            return np.zeros((self.n_runs, 3))
        a = np.clip(t0, self.start, self.end)
        b = np.clip(t1, self.start, self.end)
        terms = self.amplitude / self.omega * (np.cos(self.omega * a + self.phase) - np.cos(self.omega * b + self.phase))
        return terms @ self.select
