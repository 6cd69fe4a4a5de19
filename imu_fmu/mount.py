"""The Mount block: the ISA's assembly on the host vehicle (DESIGN §2; source §5.4 Eq. 62, §4.7 Fig. 33).

Per body axis, on the specific force and on the angular rate, the second-order transfer
function of the (quasi-rigid) assembly,

    G(s) = K·ωn² / (s² + 2ζωn·s + ωn²),

with its own K, ωn, ζ for the linear and the angular channel; the vibration environment
(:mod:`imu_fmu.vibration`) is added to the specific force *before* the filter. The
source (§5.4) sets K = 1 and recommends ζ around 1 (no overshoot, no long delay). Rigid (``rigid`` true, the
default) is G(s) = K: the outputs are K times the inputs (plus vibration), and with K = 1
and no vibration they are the inputs bit for bit.

The reference: :mod:`imu_fmu.mount_reference` integrates the same equations numerically,
one function per step: open it first.

**Exact discretisation.** The state of one channel and axis is x = (y, ẏ, z): the filtered
signal, its derivative and its running integral z = ∫y dt,

    ẋ = A x + B u,   A = [[0, 1, 0], [−ωn², −2ζωn, 0], [1, 0, 0]],   B = (0, Kωn², 0),

the transfer function augmented with the integrator, so that the output integrals θ_b,
ν_b are those of the *filtered* signals and the sensor's increments stay exact. Over a
step [t_prev, t] the input u is held at its **mean over the step**, which the exact
increments of the source's running integrals give: u = (ν(t) − ν(t_prev) + ∫vib)/Δt for
the specific force, u = (θ(t) − θ(t_prev))/Δt for the rate. With u held, the zero-order
hold discretisation (scipy.signal.cont2discrete, "zoh", the matrix exponential) is exact:
x(t) = A_d x(t_prev) + B_d u. The input's integral over the step is kept exactly (DC
gain K on the integrals); what the hold loses is the shape of the input inside the step.

Outputs: ``f_b`` = y (linear), ``omega_ib_b`` = y and ``domega_ib_b`` = ẏ (angular),
``theta_b`` = z (angular), ``nu_b`` = z (linear), ``t`` = the source's epoch. The filter
starts in steady state on the inputs at the start time (y = K·u0, ẏ = 0) and its integrals
at K times the input integrals there.

Parameters (``presets/mount_rigid.ssv`` holds the defaults): ``rigid``; ``linear_gain``,
``linear_natural_frequency_hz``, ``linear_damping_ratio``, ``angular_gain``,
``angular_natural_frequency_hz``, ``angular_damping_ratio`` (each a scalar or an array
broadcasting to (N, 3): per run and axis); the vibration parameters of
:mod:`imu_fmu.vibration`.

The step is one call of the kernel :func:`mount_kernel` on one input array in the layout of
the outputs (the FMU's flat input array, or the block's own, the inputs copied into it):
the epoch checks (a status back) and a loop over runs and axes; the vibration's value and integral, when there is vibration, are
numpy's. The block writes its outputs into the array it is given (the ports' flat output array).

Public: :class:`MountBlock`, :func:`mount_kernel`, :func:`mount_tick`, :func:`augmented_state_space`,
:func:`discretise`, :func:`step_response`, :data:`OUTPUTS`, :data:`DEFAULTS_FILE`.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from imu_fmu.vibration import VibrationEnvironment
from insfmu.fmi.ssv import read_parameter_set
from insfmu.numerics.jit import kernel
from insfmu.numerics.random_streams import RandomStreams

DEFAULTS_FILE = Path(__file__).resolve().parent / "presets" / "mount_rigid.ssv"
OUTPUTS = {"f_b": 3, "omega_ib_b": 3, "domega_ib_b": 3, "theta_b": 3, "nu_b": 3, "t": None}
CHANNELS = ("linear", "angular")


def default_parameters() -> dict:
    """A fresh copy of the Mount defaults (``presets/mount_rigid.ssv``)."""
    return read_parameter_set(DEFAULTS_FILE)


def augmented_state_space(gain: float, natural_frequency: float, damping: float):
    """(A, B, C, D) of G(s) augmented with the integral of its output; ωn in rad/s.

    States (y, ẏ, ∫y); outputs the three states.
    """
    w2 = natural_frequency ** 2
    a = np.array([[0.0, 1.0, 0.0], [-w2, -2.0 * damping * natural_frequency, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.0], [gain * w2], [0.0]])
    return a, b, np.eye(3), np.zeros((3, 1))


def discretise(gain: float, natural_frequency: float, damping: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d (3, 3), B_d (3,)) of the zero-order-hold discretisation over ``dt`` (exact for a held input)."""
    from scipy.signal import cont2discrete  # here: importing scipy.signal costs ~0.7 s, a rigid mount needs none

    ad, bd, *_ = cont2discrete(augmented_state_space(gain, natural_frequency, damping), dt, method="zoh")
    return ad, bd[:, 0]


def step_response(gain: float, natural_frequency: float, damping: float, t: np.ndarray) -> np.ndarray:
    """Analytic unit-step response of G(s) for ζ < 1:
    K[1 − e^(−ζωn t)(cos ωd t + ζ/√(1−ζ²) sin ωd t)], ωd = ωn√(1−ζ²)."""
    if not 0 < damping < 1:
        raise ValueError("step_response: the closed form here is for 0 < damping < 1")
    wd = natural_frequency * math.sqrt(1 - damping ** 2)
    decay = np.exp(-damping * natural_frequency * t)
    return gain * (1 - decay * (np.cos(wd * t) + damping / math.sqrt(1 - damping ** 2) * np.sin(wd * t)))


def _per_axis(parameters: Mapping, name: str, n_runs: int) -> np.ndarray:
    try:
        value = np.asarray(parameters[name], dtype=float)
    except KeyError:
        raise ValueError(f"mount parameter {name!r} is missing") from None
    except (TypeError, ValueError):
        raise ValueError(f"mount parameter {name}={parameters[name]!r} is not a number") from None
    try:
        value = np.broadcast_to(value, (n_runs, 3)).copy()
    except ValueError:
        raise ValueError(f"mount parameter {name!r} has shape {value.shape}; give a scalar or an array "
                         f"broadcasting to (runs, 3)") from None
    if not np.all(np.isfinite(value)):
        raise ValueError(f"mount parameter {name}={parameters[name]!r} must be finite")
    return value


#: the block's state row: the inputs θ_b, ν_b of the last step, the vibration's running
#: integral (rigid mount), the filter states (y, ẏ, z) of the linear channel's three axes
#: and of the angular channel's, K of the linear then the angular channel per axis, and the
#: vibration's value at t and integral over the step (zero without vibration)
THETA_IN, NU_IN, VIB_INTEGRAL, FILTERS = 0, 3, 6, 9
GAIN = FILTERS + 2 * 3 * 3
VIBRATION = GAIN + 2 * 3
STATE_WIDTH = VIBRATION + 6
#: the clock (run-independent): the epoch of the outputs (nan before the start), the step of ``discrete``
CLOCK_EPOCH, CLOCK_STEP = 0, 1
#: first column of each output in the output row (OUTPUTS order)
F_B, OMEGA, DOMEGA, THETA, NU, T = 0, 3, 6, 9, 12, 15
OUTPUT_WIDTH = 16
#: the ``mode`` bits of :func:`mount_kernel`: none is a rigid mount of unit gain without vibration
RIGID_GAIN, FILTERED, VIBRATING, STARTING = 1, 2, 4, 8
#: what :func:`mount_kernel` did: stepped, nothing (the epoch has not moved), nothing because the
#: epoch went back (or no start) or because ``discrete`` is not for this step
STEPPED, SAME_EPOCH, REFUSED, NEW_STEP = 0, 1, 2, 3
#: discretisations kept, one per distinct step (:meth:`MountBlock._matrices`)
DISCRETE_CACHE = 64


@kernel
def mount_kernel(x, out, state, discrete, clock, mode):
    """One step of the mount for N runs to the epoch ``t`` = ``x[0, T]`` (the start when
    ``mode`` has STARTING), the inputs in ``x`` (N, :data:`OUTPUT_WIDTH`) in the layout of the
    outputs (f_b_in … nu_b_in, t_in: the FMU's flat input array); outputs
    into ``out`` (N, :data:`OUTPUT_WIDTH`), the state row ``state`` (N, :data:`STATE_WIDTH`)
    and the ``clock`` updated; returns STEPPED, or SAME_EPOCH, REFUSED,
    NEW_STEP having changed nothing.

    ``discrete`` (N, 2, 3, 3, 4): per channel (linear, angular) and axis the rows
    [A_d | B_d] of the zero-order-hold discretisation for the step ``clock[CLOCK_STEP]``;
    the state's VIBRATION columns: the vibration's value at t and its integral over the
    step (as the module docstring's u uses them), read when ``mode`` has VIBRATING.

    * rigid (no FILTERED): f_b + vibration, ν_b + its running integral, times K if RIGID_GAIN
      (else the inputs pass bit for bit);
    * FILTERED: x ← A_d x + B_d u per axis, u the mean input over the step,
      (ν − ν_prev + ∫vib)/Δt and (θ − θ_prev)/Δt; at the start the steady state
      y = K u0, ẏ = 0, z = K·(input integral).
    """
    t = x[0, T]
    starting = mode & STARTING != 0
    filtered, vibrating = mode & FILTERED != 0, mode & VIBRATING != 0
    dt = 0.0
    if not starting:
        dt = t - clock[CLOCK_EPOCH]
        if dt == 0.0:
            return SAME_EPOCH
        if dt < 0.0 or clock[CLOCK_EPOCH] != clock[CLOCK_EPOCH]:
            return REFUSED
        if filtered and dt != clock[CLOCK_STEP]:
            return NEW_STEP
    for n in range(out.shape[0]):
        for k in range(3):
            f, w, dw = x[n, F_B + k], x[n, OMEGA + k], x[n, DOMEGA + k]
            th, v = x[n, THETA + k], x[n, NU + k]
            lin_gain, ang_gain = state[n, GAIN + k], state[n, GAIN + 3 + k]
            if filtered:
                lin, ang = FILTERS + 3 * k, FILTERS + 9 + 3 * k
                if starting:
                    state[n, lin] = lin_gain * (f + state[n, VIBRATION + k])
                    state[n, lin + 1] = 0.0
                    state[n, lin + 2] = lin_gain * v
                    state[n, ang] = ang_gain * w
                    state[n, ang + 1] = 0.0
                    state[n, ang + 2] = ang_gain * th
                else:
                    d_nu = v - state[n, NU_IN + k]
                    if vibrating:
                        d_nu = d_nu + state[n, VIBRATION + 3 + k]
                    for channel, first, u in ((0, lin, d_nu / dt), (1, ang, (th - state[n, THETA_IN + k]) / dt)):
                        m = discrete[n, channel, k]
                        x0, x1, x2 = state[n, first], state[n, first + 1], state[n, first + 2]
                        for i in range(3):  # this order: the regression references were recorded with it
                            state[n, first + i] = ((m[i, 0] * x0 + m[i, 2] * x2) + m[i, 1] * x1) + m[i, 3] * u
                out[n, F_B + k] = state[n, lin]
                out[n, NU + k] = state[n, lin + 2]
                out[n, OMEGA + k] = state[n, ang]
                out[n, DOMEGA + k] = state[n, ang + 1]
                out[n, THETA + k] = state[n, ang + 2]
            else:
                f_out, nu_out = f, v
                if vibrating:
                    if not starting:
                        state[n, VIB_INTEGRAL + k] = state[n, VIB_INTEGRAL + k] + state[n, VIBRATION + 3 + k]
                    f_out = f + state[n, VIBRATION + k]
                    nu_out = v + state[n, VIB_INTEGRAL + k]
                if mode & RIGID_GAIN:
                    out[n, F_B + k], out[n, NU + k] = lin_gain * f_out, lin_gain * nu_out
                    out[n, OMEGA + k], out[n, DOMEGA + k] = ang_gain * w, ang_gain * dw
                    out[n, THETA + k] = ang_gain * th
                else:
                    out[n, F_B + k], out[n, NU + k] = f_out, nu_out
                    out[n, OMEGA + k], out[n, DOMEGA + k], out[n, THETA + k] = w, dw, th
            state[n, THETA_IN + k] = th
            state[n, NU_IN + k] = v
        out[n, T] = t
    clock[CLOCK_EPOCH] = t
    return STEPPED


@kernel
def mount_tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    """:func:`mount_kernel` as a tick kernel (:mod:`insfmu.fmi.ticks`): ``state`` = (state,
    discrete, clock, mode) of a mount without vibration (the vibration is numpy's, before
    the kernel)."""
    return mount_kernel(x_f, y_f, state[0], state[1], state[2], state[3])


class MountBlock:
    """The mount for ``n_runs`` runs (module docstring).

    Parameters
    ----------
    parameters : mapping
        Mount parameters; missing names take the defaults of ``presets/mount_rigid.ssv``;
        an unknown name is an error.
    n_runs : int
    seed : int or sequence of ints (:mod:`insfmu.numerics.random_streams`): vibration phases
    out : array (n_runs, :data:`OUTPUT_WIDTH`), optional
        Where the block writes its outputs (the ports hand their flat output array): the
        :data:`OUTPUTS` in order, element by element; allocated when not given.
        ``outputs`` holds the named views.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, seed: int | Sequence[int] = 0,
                 out: np.ndarray | None = None):
        defaults = default_parameters()
        unknown = sorted(set(parameters) - set(defaults) - {"seed"})
        if unknown:
            raise ValueError(f"unknown mount parameter(s) {', '.join(unknown)}; valid names are listed in "
                             f"{DEFAULTS_FILE}")
        p = {**defaults, **{k: v for k, v in parameters.items() if k != "seed"}}
        self.parameters, self.n_runs = p, n_runs
        if not isinstance(p["rigid"], (bool, np.bool_)):
            raise ValueError(f"mount parameter rigid={p['rigid']!r} must be a Boolean")
        self.rigid = bool(p["rigid"])
        self.gain = np.empty((n_runs, 2, 3))              # K per channel and axis
        self.omega_n = np.empty((n_runs, 2, 3))           # ωn [rad/s]
        self.damping = np.empty((n_runs, 2, 3))
        for c, channel in enumerate(CHANNELS):
            gain = _per_axis(p, f"{channel}_gain", n_runs)
            frequency = _per_axis(p, f"{channel}_natural_frequency_hz", n_runs)
            damping = _per_axis(p, f"{channel}_damping_ratio", n_runs)
            if np.any(damping <= 0):
                raise ValueError(f"mount parameter {channel}_damping_ratio={p[f'{channel}_damping_ratio']!r} must be "
                                 f"> 0 (a second-order mount with zeta <= 0 is not stable; about 1 is advised)")
            if np.any(frequency <= 0):
                raise ValueError(f"mount parameter {channel}_natural_frequency_hz="
                                 f"{p[f'{channel}_natural_frequency_hz']!r} must be > 0")
            self.gain[:, c], self.omega_n[:, c], self.damping[:, c] = gain, 2 * np.pi * frequency, damping
        self.unit_gain = bool(np.all(self.gain == 1.0))
        self.discrete = np.zeros((n_runs, 2, 3, 3, 4))   # [A_d | B_d] per channel and axis
        self._discrete_cache: dict[float, np.ndarray] = {}
        streams = RandomStreams(seed, n_runs, ("vibration",))
        lines = int(p["vibration_psd_lines"])
        self.vibration = VibrationEnvironment(str(p["vibration_sine_lines"]), str(p["vibration_psd"]),
                                              float(p["vibration_psd_start_s"]), float(p["vibration_psd_end_s"]),
                                              lines, n_runs, streams)
        self.mode = ((FILTERED if not self.rigid else 0 if self.unit_gain else RIGID_GAIN) |
                     (VIBRATING if self.vibration.active else 0))
        self.state = np.zeros((n_runs, STATE_WIDTH))
        self.clock = np.array([math.nan, math.nan])
        self._x = np.zeros((n_runs, OUTPUT_WIDTH))       # the inputs of start() and advance() for the kernel
        if out is None:
            out = np.zeros((n_runs, OUTPUT_WIDTH))
        if out.shape != (n_runs, OUTPUT_WIDTH):
            raise ValueError(f"Mount: the output array has shape {out.shape}, not {(n_runs, OUTPUT_WIDTH)}")
        self.out = out
        self.outputs = {name: out[:, first] if name == "t" else out[:, first:first + 3]
                        for name, first in zip(OUTPUTS, (F_B, OMEGA, DOMEGA, THETA, NU, T))}

    @property
    def time(self) -> float:
        """The epoch of the outputs (nan before the start)."""
        return float(self.clock[CLOCK_EPOCH])

    def _matrices(self, dt: float) -> None:
        """[A_d | B_d] of every channel and axis for the step ``dt``: one discretisation per
        distinct (K, ωn, ζ), kept for the last :data:`DISCRETE_CACHE` distinct steps (the
        epochs' differences vary by a rounding error from step to step, over a few values)."""
        if dt not in self._discrete_cache:
            keys = np.stack([self.gain, self.omega_n, self.damping], axis=-1).reshape(-1, 3)
            unique, inverse = np.unique(keys, axis=0, return_inverse=True)
            matrices = np.empty((len(unique), 3, 4))
            for j, key in enumerate(unique):
                matrices[j, :, :3], matrices[j, :, 3] = discretise(*key, dt)
            if len(self._discrete_cache) >= DISCRETE_CACHE:
                del self._discrete_cache[next(iter(self._discrete_cache))]
            self._discrete_cache[dt] = matrices[inverse.ravel()].reshape(self.discrete.shape)
        self.discrete = self._discrete_cache[dt]
        self.clock[CLOCK_STEP] = dt

    def tick_state(self) -> tuple:
        """The ``state`` of :func:`mount_tick` (a mount without vibration)."""
        return self.state, self.discrete, self.clock, self.mode

    def _inputs(self, t: float, f_b, omega_ib_b, domega_ib_b, theta_b, nu_b) -> np.ndarray:
        """The inputs, each (N, 3) or what reshapes to it, and their epoch ``t`` in the
        kernel's one input array (:func:`mount_kernel`)."""
        for column, value in ((F_B, f_b), (OMEGA, omega_ib_b), (DOMEGA, domega_ib_b), (THETA, theta_b), (NU, nu_b)):
            self._x[:, column:column + 3] = np.asarray(value, dtype=float).reshape(self.n_runs, 3)
        self._x[:, T] = t
        return self._x

    def start(self, t0: float, f_b, omega_ib_b, domega_ib_b, theta_b, nu_b) -> dict:
        """Take the inputs at the start time t0; the outputs there."""
        self.state[:, :GAIN] = 0.0
        self.state[:, GAIN:VIBRATION] = self.gain.reshape(self.n_runs, 6)
        self.state[:, VIBRATION:] = 0.0
        if self.vibration.active:
            self.state[:, VIBRATION:VIBRATION + 3] = self.vibration.value(float(t0))
        mount_kernel(self._inputs(t0, f_b, omega_ib_b, domega_ib_b, theta_b, nu_b),
                     self.out, self.state, self.discrete, self.clock, self.mode | STARTING)
        return self.outputs

    def step(self, t: float, f_b, omega_ib_b, domega_ib_b, theta_b, nu_b) -> dict:
        """Advance to the source epoch ``t`` (outputs updated in place and returned).

        An epoch equal to the previous one (the source has not moved) leaves the outputs
        unchanged; an earlier one is an error.
        """
        return self.advance_flat(self._inputs(float(t), f_b, omega_ib_b, domega_ib_b, theta_b, nu_b))

    def advance_flat(self, x: np.ndarray) -> dict:
        """:meth:`step` with the inputs and their epoch in one (N, :data:`OUTPUT_WIDTH`) float
        array in the layout of the outputs (the FMU's flat input array): one kernel call
        (the checks are the kernel's), the vibration first, the discretisation when the
        kernel asks for it."""
        t = float(x[0, T])
        if self.mode & VIBRATING:
            if t > self.time:
                self.state[:, VIBRATION + 3:] = self.vibration.integral(self.time, t)
                if self.rigid:
                    self.state[:, VIBRATION:VIBRATION + 3] = self.vibration.value(t)
        status = mount_kernel(x, self.out, self.state, self.discrete, self.clock, self.mode)
        if status == NEW_STEP:
            self._matrices(t - self.time)
            status = mount_kernel(x, self.out, self.state, self.discrete, self.clock, self.mode)
        if status == REFUSED:
            if math.isnan(self.time):
                raise ValueError("Mount: call start() before step()")
            raise ValueError(f"Mount: the input epoch t={t!r} is before the previous one "
                             f"{self.time!r}")
        return self.outputs
