"""Calibration: the coefficients of the sensor output models, their calibrated values,
uncertainties, temperature laws, the per-run true values and the "corrected" flags.

DESIGN §5 and the source (§4.5, Fig. 34): every coefficient of the gyro and accelerometer
output models (:mod:`imu_fmu.gyro_model`, :mod:`imu_fmu.accelerometer_model`) has

* a **calibrated value** c_cal, known to the navigation side;
* an **uncertainty** u: each run draws the **true value** the sensor obeys uniformly
  inside it, c_true = c_cal + u·U(−1, 1), independently for every axis and element, from
  the seeded ``calibration`` stream (:mod:`insfmu.numerics.random_streams`);
* a **temperature law**, a polynomial of degree ≤ 3 in ΔT = T − T_ref
  (``temperature_reference_c``, the zero-error temperature, 24 °C for the default ISA):
  c(T) = c + c_t1·ΔT + c_t2·ΔT² + c_t3·ΔT³ (source §4.4.2, "third order approximation on
  temperature"); the law is calibrated (the same for the true and calibrated sets), so
  the temperature error left after correction is that of the *measured* temperature;
* a Boolean **corrected**: whether the navigation side (SensorCorrection) removes the term
  with the calibrated value at the measured temperature, or leaves it in the data.

Parameters, for each coefficient ``<name>`` of :data:`COEFFICIENTS` (datasheet units in
the name, its :class:`insfmu.fmi.units.Unit` in the declaration): ``<name>`` (calibrated value at T_ref),
``<name>_uncertainty`` (half-width of the uniform draw, same unit), ``<name>_corrected``,
``<name>_t1``, ``<name>_t2``, ``<name>_t3`` (per °C, °C², °C³, same unit). All axes share
the parameter values ("all axes equal", DESIGN §5); the true values differ per axis.

**SensorCorrection binds the same parameter set** (the same ``.ssv`` preset, or the same
``preset`` name): it reads the calibrated values, temperature laws and flags with
:func:`calibrated_banks` from the same parameters the ImuSensor uses, so that the two
sides can never disagree on what was calibrated. The true values never leave the
ImuSensor (they are in no output and no file); a test or a report gets them from
:attr:`imu_fmu.imu_sensor.ImuSensorBlock.true_gyro` / ``true_accel``.

The block kernels evaluate the temperature laws with :func:`coefficients_at` on a bank's
:meth:`~CoefficientBank.packed` arrays (one run at a time, Horner as below).

Public: :class:`Coefficient`, :data:`COEFFICIENTS`, :data:`GYRO`, :data:`ACCEL` (the banks'
columns, :func:`insfmu.numerics.layout.layout`), :data:`GYRO_LAYOUT`, :data:`ACCEL_LAYOUT`,
:class:`CoefficientBank` (``at``, ``get``, ``active_terms``, ``corrected_only``, ``packed``),
:func:`coefficients_at`, :func:`coefficient_parameter_names`, :func:`calibrated_banks`,
:func:`draw_true_bank`, :func:`real_parameter`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from insfmu.fmi import units as fmi
from insfmu.numerics.jit import kernel
from insfmu.numerics.layout import layout
from insfmu.numerics.random_streams import RandomStreams

#: suffixes of the parameters that every coefficient has besides its calibrated value
SUFFIXES = ("_uncertainty", "_corrected", "_t1", "_t2", "_t3")


@dataclass(frozen=True)
class Coefficient:
    """One coefficient of an output model, for each of the three sensors of a triad."""

    sensor: str        #: "gyro" or "accel"
    key: str           #: name in the model's layout
    name: str          #: parameter name (datasheet unit in it)
    elements: int      #: elements per axis (e.g. 2 misalignments, 3 g-sensitivities)
    unit: fmi.Unit     #: the parameter's unit
    description: str
    acceleration_term: bool = False  #: zero for an optical gyro

    @property
    def factor(self) -> float:
        """Multiply the parameter value by it to get SI."""
        return self.unit.factor


#: the coefficients, in column order of the banks (:data:`GYRO`, :data:`ACCEL`): a new term is one line here
COEFFICIENTS: tuple[Coefficient, ...] = (
    Coefficient("gyro", "bias", "gyro_bias_deg_h", 1, fmi.DEG_H, "gyro bias B (fixed part; the draw is the turn-on part)"),
    Coefficient("gyro", "scale_factor", "gyro_scale_factor_ppm", 1, fmi.PPM, "gyro scale-factor error"),
    Coefficient("gyro", "asymmetry", "gyro_scale_factor_asymmetry_ppm", 1, fmi.PPM,
                "gyro scale-factor asymmetry: slope error +a for positive, -a for negative rates"),
    Coefficient("gyro", "k2", "gyro_k2_ppm_per_deg_s", 1, fmi.PPM / fmi.DEG_S,
                "gyro second-order scale-factor non-linearity (term K2*w^2)"),
    Coefficient("gyro", "k3", "gyro_k3_ppm_per_deg_s2", 1, fmi.PPM / fmi.DEG_S ** 2,
                "gyro third-order scale-factor non-linearity (term K3*w^3)"),
    Coefficient("gyro", "misalignment", "gyro_misalignment_urad", 2, fmi.URAD,
                "gyro misalignment / cross-coupling to the two other body axes"),
    Coefficient("gyro", "g_sensitivity", "gyro_g_sensitivity_deg_h_per_g", 3, fmi.DEG_H / fmi.G,
                "gyro g-sensitivity (mass unbalance) to the specific force along body x, y, z", True),
    Coefficient("gyro", "g2_sensitivity", "gyro_g2_sensitivity_deg_h_per_g2", 6, fmi.DEG_H / fmi.G ** 2,
                "gyro g^2-sensitivity (anisoelasticity) to fx^2, fy^2, fz^2, fx*fy, fx*fz, fy*fz", True),
    Coefficient("gyro", "anisoinertia", "gyro_anisoinertia_deg_h_per_deg_s2", 1,
                fmi.DEG_H / fmi.DEG_S ** 2, "gyro anisoinertia: term in the product of the two other axes' rates"),
    Coefficient("accel", "bias", "accel_bias_ug", 1, fmi.UG, "accelerometer bias K0 (fixed part)"),
    Coefficient("accel", "scale_factor", "accel_scale_factor_ppm", 1, fmi.PPM, "accelerometer scale-factor error (K1)"),
    Coefficient("accel", "asymmetry", "accel_scale_factor_asymmetry_ppm", 1, fmi.PPM,
                "accelerometer scale-factor asymmetry: +a for positive, -a for negative input"),
    Coefficient("accel", "k2", "accel_k2_ug_per_g2", 1, fmi.UG / fmi.G ** 2, "accelerometer second-order non-linearity K2"),
    Coefficient("accel", "k3", "accel_k3_ug_per_g3", 1, fmi.UG / fmi.G ** 3, "accelerometer third-order non-linearity K3"),
    Coefficient("accel", "misalignment_hinge", "accel_misalignment_hinge_urad", 1, fmi.URAD,
                "accelerometer misalignment about the hinge (output) axis, times the pendulum-axis input"),
    Coefficient("accel", "misalignment_pendulum", "accel_misalignment_pendulum_urad", 1, fmi.URAD,
                "accelerometer misalignment about the pendulum axis, times minus the hinge-axis input"),
    Coefficient("accel", "cross_coupling", "accel_cross_coupling_ug_per_g2", 2, fmi.UG / fmi.G ** 2,
                "accelerometer cross-coupling Kip (input x pendulum) and Kio (input x hinge)"),
    Coefficient("accel", "angular_acceleration", "accel_angular_acceleration_sensitivity", 1, fmi.M_S2 / fmi.RAD_S2,
                "accelerometer sensitivity to the angular acceleration about its hinge axis"),
    Coefficient("accel", "angular_rate", "accel_angular_rate_sensitivity", 1, fmi.M_S2 / fmi.RAD_S ** 2,
                "accelerometer sensitivity to the product of the rates about its input and pendulum axes"),
)


def _columns(name: str, sensor: str):
    return layout(name, *((c.key, c.elements) for c in COEFFICIENTS if c.sensor == sensor))


#: the columns of a gyro bank's last axis: coefficient key → its first element, ``size`` 17 elements
#: per axis (the output model reads ``c[k, GYRO.misalignment + 1]``)
GYRO = _columns("GyroCoefficients", "gyro")
#: the columns of an accelerometer bank's last axis (``size`` 11 elements per axis)
ACCEL = _columns("AccelCoefficients", "accel")
#: coefficient key → slice of the last axis of a gyro bank
GYRO_LAYOUT = {key: GYRO.span(key) for key in GYRO.widths}
#: coefficient key → slice of the last axis of an accelerometer bank
ACCEL_LAYOUT = {key: ACCEL.span(key) for key in ACCEL.widths}
SENSORS = ("gyro", "accel")


def coefficient_parameter_names() -> list[str]:
    """Every parameter name of the coefficients, in table order."""
    return [c.name + s for c in COEFFICIENTS for s in ("",) + SUFFIXES]


@kernel
def coefficients_at(bank, thermal, first, n, delta_t, out):
    """The coefficients of run n at ΔT = ``delta_t`` into ``out`` (3, ≥ E): for the elements
    e with ``thermal[first + e]``, c(T) = c + ΔT·(c_t1 + ΔT·(c_t2 + ΔT·c_t3)) (Horner), the others
    c. ``bank`` is (N, 3, E, 4) of :meth:`CoefficientBank.packed`."""
    for k in range(3):
        for e in range(bank.shape[2]):
            c = bank[n, k, e, 0]
            if thermal[first + e]:
                c = c + delta_t * (bank[n, k, e, 1] + delta_t * (bank[n, k, e, 2] + delta_t * bank[n, k, e, 3]))
            out[k, e] = c


@kernel
def _values_at(bank, thermal, delta_t, out):
    for n in range(out.shape[0]):
        coefficients_at(bank, thermal, 0, n, delta_t[n], out[n])


@dataclass
class CoefficientBank:
    """The coefficients of one triad (gyro or accelerometer) for N runs, in SI.

    ``value[n, axis, e]`` is element e (:data:`GYRO_LAYOUT` / :data:`ACCEL_LAYOUT`) for
    sensor ``axis`` of run n at the reference temperature; ``temperature[n, axis, e, k]``
    the coefficient of ΔT^(k+1), or None when every temperature law is zero.
    ``corrected[key]`` is the "corrected by the navigation side" flag.
    """

    sensor: str
    value: np.ndarray
    temperature: np.ndarray | None
    corrected: dict[str, bool]
    _packed: tuple | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def layout(self) -> dict[str, slice]:
        return GYRO_LAYOUT if self.sensor == "gyro" else ACCEL_LAYOUT

    def at(self, delta_t: np.ndarray | float) -> np.ndarray:
        """Values at ΔT = T − T_ref (scalar or (N,), the ISA's temperature): (N, 3, E),
        c(T) = c + c_t1·ΔT + c_t2·ΔT² + c_t3·ΔT³ (:func:`coefficients_at`)."""
        if self.temperature is None:
            return self.value
        bank, thermal = self.packed()
        out = np.empty(self.value.shape)
        _values_at(bank, thermal, np.zeros(self.value.shape[0]) + delta_t, out)
        return out

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """``(bank, thermal)`` for :func:`coefficients_at`: ``bank[n, axis, e]`` is
        (value, c_t1, c_t2, c_t3), (N, 3, E, 4); ``thermal[e]`` whether element e has a
        temperature law in some run and axis, (E,) bool. Computed once (a bank is not changed
        after it is made)."""
        if self._packed is None:
            self._packed = self._pack()
        return self._packed

    def _pack(self) -> tuple[np.ndarray, np.ndarray]:
        bank = np.zeros(self.value.shape + (4,))
        bank[..., 0] = self.value
        if self.temperature is None:
            return bank, np.zeros(self.value.shape[2], bool)
        bank[..., 1:] = self.temperature
        return bank, np.any(self.temperature, axis=(0, 1, 3))

    def active_terms(self) -> frozenset[str]:
        """Keys of the coefficients that are not zero (value or temperature law) in some run."""
        return frozenset(key for key, where in self.layout.items()
                         if np.any(self.value[..., where]) or
                         (self.temperature is not None and np.any(self.temperature[..., where, :])))

    def corrected_only(self) -> "CoefficientBank":
        """A copy whose coefficients not flagged "corrected" are zero: what the navigation
        side removes (SensorCorrection inverts the model with this bank)."""
        value = self.value.copy()
        temperature = None if self.temperature is None else self.temperature.copy()
        for key, where in self.layout.items():
            if not self.corrected[key]:
                value[..., where] = 0.0
                if temperature is not None:
                    temperature[..., where, :] = 0.0
        if temperature is not None and not np.any(temperature):
            temperature = None
        return CoefficientBank(self.sensor, value, temperature, dict(self.corrected))

    def get(self, key: str, delta_t: np.ndarray | float = 0.0) -> np.ndarray:
        """The elements of one coefficient at ΔT, (N, 3, elements)."""
        return self.at(delta_t)[..., self.layout[key]]


def real_parameter(parameters: Mapping, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """A Real parameter as an array broadcast to ``shape`` (a scalar is shared); ValueError
    naming it if it is missing, not a number, not finite or of a shape that does not fit."""
    try:
        value = np.asarray(parameters[name], dtype=float)
    except KeyError:
        raise ValueError(f"sensor parameter {name!r} is missing") from None
    except (TypeError, ValueError):
        raise ValueError(f"sensor parameter {name}={parameters[name]!r} is not a number") from None
    if not np.all(np.isfinite(value)):
        raise ValueError(f"sensor parameter {name}={parameters[name]!r} must be finite")
    try:
        return np.broadcast_to(value, shape).astype(float)
    except ValueError:
        raise ValueError(f"sensor parameter {name!r} has shape {value.shape}; give a scalar or an "
                         f"array that broadcasts to (runs, axes, elements) = {shape}") from None


def calibrated_banks(parameters: Mapping, n_runs: int = 1) -> tuple[CoefficientBank, CoefficientBank, dict]:
    """The calibrated gyro and accelerometer banks, and the uncertainties, from parameters.

    This is what the navigation side knows: SensorCorrection calls it with the same
    parameters as the ImuSensor. Returns ``(gyro, accel, uncertainty)`` where
    ``uncertainty[sensor]`` is the (N, 3, E) array of half-widths in SI.

    Raises ValueError for a missing, non-finite or negative-uncertainty parameter.
    """
    banks, uncertainty = {}, {}
    for sensor in SENSORS:
        layout, size = (GYRO_LAYOUT, GYRO.size) if sensor == "gyro" else (ACCEL_LAYOUT, ACCEL.size)
        value = np.zeros((n_runs, 3, size))
        spread = np.zeros((n_runs, 3, size))
        temperature = np.zeros((n_runs, 3, size, 3))
        corrected = {}
        for c in COEFFICIENTS:
            if c.sensor != sensor:
                continue
            shape = (n_runs, 3, c.elements)
            where = layout[c.key]
            value[..., where] = real_parameter(parameters, c.name, shape) * c.factor
            u = real_parameter(parameters, c.name + "_uncertainty", shape)
            if np.any(u < 0):
                raise ValueError(f"sensor parameter {c.name}_uncertainty={parameters[c.name + '_uncertainty']!r} "
                                 f"is negative; an uncertainty is a half-width >= 0 [{c.unit.name}]")
            spread[..., where] = u * c.factor
            for k in range(3):
                temperature[..., where, k] = real_parameter(parameters, f"{c.name}_t{k + 1}", shape) * c.factor
            flag = parameters.get(c.name + "_corrected")
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"sensor parameter {c.name}_corrected={flag!r} must be a Boolean (true/false)")
            corrected[c.key] = bool(flag)
        banks[sensor] = CoefficientBank(sensor, value, temperature if np.any(temperature) else None, corrected)
        uncertainty[sensor] = spread
    return banks["gyro"], banks["accel"], uncertainty


def draw_true_bank(calibrated: CoefficientBank, uncertainty: np.ndarray,
                   streams: RandomStreams) -> CoefficientBank:
    """The true coefficients of one run set: c_true = c_cal + u·U(−1, 1) per element.

    Every element is drawn, whatever its uncertainty (zero gives c_cal), so that giving
    one coefficient an uncertainty leaves the draws of the others unchanged. The gyro
    and accelerometer draws come one after the other from the ``calibration`` stream.
    """
    draw = streams.uniform("calibration", calibrated.value.shape[1:])
    return CoefficientBank(calibrated.sensor, calibrated.value + uncertainty * draw,
                           calibrated.temperature, dict(calibrated.corrected))
