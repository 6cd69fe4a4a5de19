"""The Gnss block: position and velocity fixes of the truth, with errors, latency and outages.

Plain numpy, free of FMI (DESIGN §10); ``gnss_slave.py`` only copies values. N runs
share the fix schedule (epochs, latency, outages); each run has its own errors.

**Epochs and time tag.** Fixes are measured at the epochs t = k·``fix_interval``
(k integer, absolute time; 1 s, 2 s or 3 s for the 1, 0.5 and 0.33 Hz of the source,
any positive value accepted). The block is fed the truth ``r_i``, ``v_i`` *with its
epoch* ``t`` (the Trajectory output ``t``). At each step it measures the truth it
received if that epoch has reached the next k·interval, and tags the fix with the
truth's own epoch, not with its step time: the tag ``fix_t`` is the epoch of the
position it measured, exactly, whatever the master's order. Stepping at the fix
interval or any divisor of it, the truth it reads is of the epoch k·step (our master
hands a slower block its faster source's value at the step start, as Jacobi coupling
and libcosim do: :mod:`insfmu.cosim.schedule`), so the tag is k·interval; otherwise the tag
is the first truth epoch past it (still exact as a tag).

**Latency.** The fix reaches the navigation ``latency`` after its epoch: the output
``fix_arrival_t`` = ``fix_t`` + latency says when (the t_u of
:mod:`nav_fmu.hybridisation`), and the Strapdown applies a fix when its own epoch has
reached that arrival, not when it first sees it. The fix is released on the outputs
(``fix_count`` incremented) at the end of the first step whose end reaches its arrival,
so a master that hands values over at the step ends (Jacobi, libcosim) delivers it at
most one Gnss step late; under Gauss-Seidel the navigation reads it in the same step
and holds it until its arrival. The latency must be below the fix interval (one fix in
flight at a time): 0 ≤ latency < fix_interval.

**Errors** (ECI axes, independent per axis, our model; the source set them to zero for
its hybridisation study): white noise plus a first-order Gauss-Markov process,

    e_k = b_k + σ_w w_k,   b_k = φ b_{k−1} + σ_m √(1 − φ²) u_k,   φ = exp(−Δt_k/τ),

with w, u standard normal, b_0 ~ N(0, σ_m²) (stationary from the start), Δt_k the time
since the previous fix (Gelb, *Applied Optimal Estimation*, 1974, §3.8; Groves 2013
§14.2.6 for the discretisation); one such model for the position, one for the velocity.

**Outages** (``outages``): windows "start end" in seconds, separated by ";" — a fix
whose epoch lies in [start, end) is released with ``fix_valid`` false (the receiver has
no solution). The default "0 35" is the source's gap after release: 5 s near the fighter
plus 30 s acquisition (DESIGN §6).

**Seeds**: ``seed`` (the FMU derives it from the run seed and its instance name,
:mod:`insfmu.fmi.seeding`) is split into four independent streams (position white, position Markov, velocity white,
velocity Markov: :class:`insfmu.numerics.random_streams.RandomStreams`), so that one term's
parameters never change another's draws; one seed per run gives run k the draws of a
one-run block seeded alike (the batch engine's lanes). Draws are made at every epoch, inside outages
too, so the draws do not depend on the outage windows.

**Presets** (``preset``): ``insfmu``, the errors above (``gnss.ssv``, the default), and
``source``, fixes without error as the source's hybridisation study had them
(``presets/source.ssv``); parameters set beside a preset override it.

Public: :class:`GnssBlock`, :func:`gnss_tick`, :func:`parse_outages`, :func:`default_parameters`,
:func:`preset_parameters`, :data:`PRESETS`, :data:`OUTPUTS`, :data:`DEFAULTS_FILE`.
"""
from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Mapping

import numpy as np

from insfmu.fmi.ssv import read_parameter_set
from insfmu.fmi.ticks import IN_PYTHON, STEPPED
from insfmu.numerics.jit import kernel
from insfmu.numerics.random_streams import RandomStreams

DEFAULTS_FILE = Path(__file__).resolve().parent / "gnss.ssv"
#: preset → its parameter set: ours (errors of a real receiver) and the source's (no error)
PRESETS = {"insfmu": DEFAULTS_FILE, "source": Path(__file__).resolve().parent / "presets" / "source.ssv"}
#: output name → (number of components or None, kind)
OUTPUTS = {"fix_r_i": (3, float), "fix_v_i": (3, float), "fix_t": (None, float),
           "fix_arrival_t": (None, float), "fix_count": (None, int), "fix_valid": (None, bool)}
#: times closer than this [s] are equal (the master's float times carry rounding)
TIME_TOLERANCE = 1e-9
STREAMS = ("position_white", "position_markov", "velocity_white", "velocity_markov")


def default_parameters() -> dict:
    """A fresh copy of the default parameter set (``gnss.ssv``)."""
    return read_parameter_set(DEFAULTS_FILE)


def preset_parameters(preset: str, given: Mapping) -> dict:
    """The parameters of ``preset`` (:data:`PRESETS`) with those ``given`` over them."""
    if preset not in PRESETS:
        raise ValueError(f"gnss parameter preset={preset!r}: valid presets are {', '.join(map(repr, PRESETS))}")
    return {**read_parameter_set(PRESETS[preset]), **given}


def parse_outages(text: str) -> list[tuple[float, float]]:
    """Outage windows of the ``outages`` parameter: "start end; start end; ..." [s]."""
    windows = []
    for part in (p.strip() for p in str(text).split(";")):
        if not part:
            continue
        fields = part.replace(",", " ").split()
        try:
            start, end = (float(x) for x in fields)
        except ValueError:
            raise ValueError(f"gnss parameter outages={text!r}: window {part!r} is not two numbers "
                             f"'start end' [s]; separate windows with ';', e.g. '0 35; 100 110'") from None
        if not end > start:
            raise ValueError(f"gnss parameter outages={text!r}: window {part!r} ends before it starts")
        windows.append((start, end))
    return windows


class GnssBlock:
    """GNSS receiver of N runs (module docstring).

    Parameters
    ----------
    parameters : mapping
        By name; missing names take the defaults of ``gnss.ssv``.
    n_runs : int
    t_start : float
        Start of the run [s]: the first epoch is the first k·interval ≥ t_start.
    outputs : mapping, optional
        The arrays to write the outputs into, by name (:data:`OUTPUTS`; the ports hand
        the views of their output arrays); allocated when not given.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, t_start: float = 0.0,
                 outputs: Mapping[str, np.ndarray] | None = None):
        defaults = default_parameters()
        unknown = sorted(set(parameters) - set(defaults))
        if unknown:
            raise ValueError(f"unknown gnss parameter(s) {', '.join(unknown)}; valid names are listed "
                             f"in {DEFAULTS_FILE}")
        p = {**defaults, **parameters}
        self.parameters = p
        self.n_runs = n = int(n_runs)
        self.interval = float(p["fix_interval"])
        if not self.interval > 0:
            raise ValueError(f"gnss parameter fix_interval={self.interval!r} s: give a positive interval "
                             f"(1, 2 or 3 s for 1, 0.5 or 0.33 Hz)")
        self.latency = float(p["latency"])
        if not 0 <= self.latency < self.interval:
            raise ValueError(f"gnss parameter latency={self.latency!r} s: valid latencies are "
                             f"0 <= latency < fix_interval={self.interval!r} s (a fix must arrive "
                             f"before the next one is measured)")
        for name in ("position_white_sigma", "position_markov_sigma",
                     "velocity_white_sigma", "velocity_markov_sigma"):
            if not float(p[name]) >= 0:
                unit = "m" if name.startswith("position") else "m/s"
                raise ValueError(f"gnss parameter {name}={p[name]!r} {unit}: a standard deviation must "
                                 f"be >= 0")
        for name in ("position_markov_tau", "velocity_markov_tau"):
            if not float(p[name]) > 0:
                raise ValueError(f"gnss parameter {name}={p[name]!r} s: a correlation time must be > 0")
        if np.any(np.asarray(p["seed"]) < 0):
            raise ValueError(f"gnss parameter seed={p['seed']}: give a non-negative integer (or one per run)")
        self.streams = RandomStreams(p["seed"], n, STREAMS)
        self.outages = parse_outages(p["outages"])
        self.markov = {"position": None, "velocity": None}   # b_k (N, 3), drawn at the first fix
        self.last_epoch = None
        self.next_index = int(np.ceil(t_start / self.interval - TIME_TOLERANCE))
        #: the truth epochs below this are not measured (the next k·interval, less the tolerance)
        self.measure_from = self.next_index * self.interval - TIME_TOLERANCE
        #: measured fixes not released yet: (tag, r, v, valid, release time tag + latency)
        self.in_flight: deque = deque()
        self.release_at = np.inf  #: release time of the first fix in flight
        if outputs is None:
            outputs = {name: np.zeros((n,) if size is None else (n, size), dtype=kind)
                       for name, (size, kind) in OUTPUTS.items()}
        for name, (size, kind) in OUTPUTS.items():
            shape = (n,) if size is None else (n, size)
            if outputs[name].shape != shape or outputs[name].dtype != np.dtype(kind):
                raise ValueError(f"gnss: the output {name} must be an array {shape} of {kind.__name__}")
            outputs[name][...] = 0
        self.outputs = dict(outputs)
        self.outputs["fix_t"][...] = t_start
        self.outputs["fix_arrival_t"][...] = t_start

    # -- error model -------------------------------------------------------------------
    def _error(self, quantity: str, dt: float | None) -> np.ndarray:
        p = self.parameters
        sigma_m = float(p[f"{quantity}_markov_sigma"])
        tau = float(p[f"{quantity}_markov_tau"])
        u = self.streams.normal(f"{quantity}_markov", (3,))
        w = self.streams.normal(f"{quantity}_white", (3,))
        b = self.markov[quantity]
        if b is None:
            b = sigma_m * u
        else:
            phi = np.exp(-dt / tau)
            b = phi * b + sigma_m * np.sqrt(1.0 - phi * phi) * u
        self.markov[quantity] = b
        return b + float(p[f"{quantity}_white_sigma"]) * w

    def in_outage(self, t: float) -> bool:
        return any(start - TIME_TOLERANCE <= t < end - TIME_TOLERANCE for start, end in self.outages)

    # -- the block ---------------------------------------------------------------------
    def _measure(self, r_i: np.ndarray, v_i: np.ndarray, t_truth: float) -> None:
        """Measure the truth of epoch ``t_truth`` when it has reached the next epoch
        k·interval (less the tolerance: :attr:`measure_from`)."""
        dt = None if self.last_epoch is None else t_truth - self.last_epoch
        e_r, e_v = self._error("position", dt), self._error("velocity", dt)
        self.last_epoch = t_truth
        self.next_index = int(np.floor(t_truth / self.interval + TIME_TOLERANCE)) + 1
        self.measure_from = self.next_index * self.interval - TIME_TOLERANCE
        r_i = np.asarray(r_i, dtype=float).reshape(self.n_runs, 3)
        v_i = np.asarray(v_i, dtype=float).reshape(self.n_runs, 3)
        self.in_flight.append((t_truth, r_i + e_r, v_i + e_v, not self.in_outage(t_truth), t_truth + self.latency))
        self.release_at = self.in_flight[0][4]

    def _release(self, now: float) -> None:
        """Release the fixes in flight whose release time tag + latency has come (to
        within the tolerance) by ``now``."""
        out = self.outputs
        while self.in_flight and self.in_flight[0][4] <= now + TIME_TOLERANCE:
            tag, r_fix, v_fix, valid, arrival = self.in_flight.popleft()
            out["fix_t"][...] = tag
            out["fix_arrival_t"][...] = arrival
            out["fix_valid"][...] = valid
            if valid:
                out["fix_r_i"][...] = r_fix
                out["fix_v_i"][...] = v_fix
            out["fix_count"] += 1
        self.release_at = self.in_flight[0][4] if self.in_flight else np.inf

    def outputs_at_start(self, r_i: np.ndarray, v_i: np.ndarray, t: float) -> dict[str, np.ndarray]:
        """Outputs at the start time, from the truth at ``t`` (a fix if ``t`` is an epoch and
        the latency is zero)."""
        if not float(t) < self.measure_from:
            self._measure(r_i, v_i, float(t))
        self._release(float(t))
        return self.outputs

    def tick_state(self, column: int) -> tuple:
        """The ``state`` of :func:`gnss_tick`, the truth epoch at ``column`` of the inputs."""
        return column, self.measure_from, self.release_at

    def step(self, r_i: np.ndarray, v_i: np.ndarray, t_truth: float, t: float, h: float
             ) -> dict[str, np.ndarray]:
        """Step [t, t + h] with the truth ``r_i``, ``v_i`` (N, 3) of epoch ``t_truth``.

        Returns the outputs at t + h (arrays updated in place, :data:`OUTPUTS`). An
        invalid fix (outage) keeps the previous fix_r_i, fix_v_i on the outputs. Most
        steps neither measure nor release: two comparisons.
        """
        if not t_truth < self.measure_from:
            self._measure(r_i, v_i, float(t_truth))
        if self.release_at <= t + h + TIME_TOLERANCE:
            self._release(float(t) + float(h))
        return self.outputs


@kernel
def gnss_tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    """:meth:`GnssBlock.step` as a tick kernel (:mod:`insfmu.fmi.ticks`) for the steps that
    neither measure nor release (most: two comparisons, nothing to do), ``state`` = (the
    column of the truth epoch, :attr:`GnssBlock.measure_from`, :attr:`GnssBlock.release_at`);
    the others in Python (:data:`insfmu.fmi.ticks.IN_PYTHON`)."""
    if not x_f[0, state[0]] < state[1] or state[2] <= t + h + TIME_TOLERANCE:
        return IN_PYTHON
    return STEPPED
