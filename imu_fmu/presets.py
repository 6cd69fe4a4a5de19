"""ISA presets: the parameter sets of the ImuSensor (and of SensorCorrection), as ``.ssv`` files.

Presets are immutable data (STYLE: never a module-level dict a call mutates): every read
returns a fresh dict. The files live in ``imu_fmu/presets/`` (inside an FMU in
``resources/imu_fmu/presets/``), each naming its source in a comment:

======================  ==============================================================
``quasar3000``          the default ISA, DESIGN §5 (source table 10, Quasar 3000 manual)
``ariane5_class``       the same ISA described by IEEE 952 terms, with the Ariane 5 ISA
                        rate range the source quotes (the spin is 3.6× that range)
``tactical_mems``       Safran Sensonor STIM300 datasheet figures
``navigation_grade``    Honeywell HG9900 brochure figures
``ideal``               every error off (the source's "ideal sensors" runs)
======================  ==============================================================

Files ``mount_*.ssv`` in the same folder are Mount parameter sets, not ISA presets.

**Every preset holds every parameter** (tests check it), so a preset bound to an FMU
leaves nothing to the FMU's start values.

**The ``preset`` parameter** (String) names the preset the parameters start from.
:func:`resolve_parameters` merges the named preset's values with every parameter given;
the FMUs give the parameters their importer set (``BlockSlave.assigned_parameters``),
whatever their value. So ``--set Imu.preset=tactical_mems`` selects that ISA, ``--set
Imu.preset=tactical_mems --set Imu.gyro_arw_deg_rt_h=0.3`` changes one figure of it, and
binding a preset ``.ssv`` file directly gives the same result. SensorCorrection resolves
its parameters with the same function, so both sides see the same ISA.

Public: :data:`PRESETS_DIR`, :data:`DEFAULT_PRESET`, :func:`preset_names`,
:func:`preset_path`, :func:`read_preset`, :func:`default_parameters`,
:func:`resolve_parameters`, :func:`parameter_declarations`, :func:`parameter_domains`,
:func:`fmu_parameters`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

from imu_fmu.calibration import COEFFICIENTS
from imu_fmu.failures import FAILURE_MODES, FAILURE_SENSORS
from insfmu.fmi import units as fmi
from insfmu.fmi.domains import Domain, boolean, non_negative, one_of, positive, real
from insfmu.fmi.seeding import SEED
from insfmu.fmi.ssv import read_parameter_set

PRESETS_DIR = Path(__file__).resolve().parent / "presets"
DEFAULT_PRESET = "quasar3000"
#: names that are FMU parameters but not preset contents
NOT_IN_PRESETS = ("preset", "seed")
#: the time laws of the in-run biases (imu_fmu.imu_sensor)
BIAS_LAWS = ("constant", "linear", "asymptotic")
#: the failure magnitude is in the failed triad's SI unit (``failure_sensor``): no one unit
FAILURE_MAGNITUDE = fmi.Unit("rad/s or m/s2", None)

def _preset_files() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in PRESETS_DIR.glob("*.ssv") if not p.stem.startswith("mount_")))


# -- the domains' limits (insfmu.fmi.domains), in the datasheet units of the names
#: a million datasheet units bounds every real ISA's error by far: 1e6 ppm is 100 %, 1e6 deg/h
#: 280 deg/s, 1e6 ug 1 g, 1e6 urad 1 rad; beyond it a value is a slip (a unit, an exponent)
MILLION = 1e6
_MILLION_WHY = "a million datasheet units (1e6 ppm = 100 %, 1e6 deg/h = 280 deg/s, 1e6 ug = 1 g) bounds any ISA's error"
COEFFICIENT = real(-MILLION, MILLION, _MILLION_WHY)
UNCERTAINTY = non_negative(MILLION, "a half-width; " + _MILLION_WHY)
ERROR_SIZE = non_negative(MILLION, _MILLION_WHY)
#: an ISA temperature: above absolute zero, below 200 degC (military ISAs run from -55 to +85 degC)
TEMPERATURE = real(-273.15, 200, "above absolute zero, below 200 degC (military ISAs operate in -55 to +85 degC)",
                   low_open=True)
#: a change of the ISA's temperature: 100 K is beyond any heat soak an operating ISA survives
TEMPERATURE_CHANGE = real(-100, 100, "an ISA's temperature change in flight; 100 K is beyond what one survives")
#: a rate of the ISA: 100 kHz, beyond any strapdown ISA's output rate (a few kHz)
RATE_HZ = positive(1e5, "beyond any strapdown ISA's output rate (a few kHz)")

#: unit (of a Real, else None), description and domain of the parameters that are not model coefficients
_DECLARATIONS: dict[str, tuple[fmi.Unit | None, str, Domain]] = {
    "sample_rate_hz": (fmi.HZ, "sample (INS) rate [Hz]; the ImuSensor's communication step must be 1/sample_rate_hz",
                       RATE_HZ),
    "temperature_reference_c": (fmi.DEGC, "reference (zero-error) temperature T_ref of the coefficients [degC]",
                                TEMPERATURE),
    "temperature_setpoint_c": (fmi.DEGC, "controlled ISA temperature [degC]", TEMPERATURE),
    "temperature_bump_c": (fmi.K, "amplitude of the heating bump around max dynamic pressure, a temperature "
                                  "difference [K]", TEMPERATURE_CHANGE),
    "temperature_bump_time_s": (fmi.S, "time of the bump's peak [s]", real()),
    "temperature_bump_width_s": (fmi.S, "width (standard deviation) of the bump [s], > 0", positive()),
    "temperature_rate_hz": (fmi.HZ, "temperature acquisition rate [Hz]; its period must be a whole number of samples",
                            RATE_HZ),
    "temperature_max_error_c": (fmi.K, "maximum temperature measurement error (uniform draw), a temperature "
                                       "difference [K], >= 0",
                                non_negative(100, "a temperature difference; 100 K is no thermometer")),
    "gyro_optical": (None, "optical gyros: every acceleration term of the gyro model is zero", boolean()),
    "gyro_bias_in_run_law": (None, "in-run gyro bias time law: constant | linear | asymptotic", one_of(*BIAS_LAWS)),
    "gyro_bias_in_run_deg_h": (fmi.DEG_H, "in-run gyro bias amplitude A (true value drawn uniformly in +-A per axis) "
                                          "[deg/h]", UNCERTAINTY),
    "gyro_bias_in_run_time_s": (fmi.S, "in-run gyro bias time T: linear A*t/T, asymptotic A*(1-exp(-t/T)) [s], > 0",
                                positive()),
    "accel_bias_in_run_law": (None, "in-run accelerometer bias time law: constant | linear | asymptotic",
                              one_of(*BIAS_LAWS)),
    "accel_bias_in_run_ug": (fmi.UG, "in-run accelerometer bias amplitude A (drawn uniformly in +-A per axis) [ug]",
                             UNCERTAINTY),
    "accel_bias_in_run_time_s": (fmi.S, "in-run accelerometer bias time T [s], > 0", positive()),
    "gyro_random_max_deg_h": (fmi.DEG_H, "dynamic random error: per-sample gyro rate error uniform in +-max [deg/h], "
                                         ">= 0", ERROR_SIZE),
    "accel_random_max_ug": (fmi.UG, "dynamic random error: per-sample accelerometer error uniform in +-max [ug], >= 0",
                            ERROR_SIZE),
    "gyro_arw_deg_rt_h": (fmi.DEG_RT_H, "IEEE 952 angle random walk N [deg/sqrt(h)], >= 0", ERROR_SIZE),
    "gyro_bias_instability_deg_h": (fmi.DEG_H, "IEEE 952 gyro bias instability B (Allan floor 0.664 B) [deg/h], >= 0",
                                    ERROR_SIZE),
    "gyro_rrw_deg_h_rt_h": (fmi.DEG_H_RT_H, "IEEE 952 gyro rate random walk K [deg/h/sqrt(h)], >= 0", ERROR_SIZE),
    "accel_vrw_m_s_rt_h": (fmi.M_S_RT_H, "velocity random walk [m/s/sqrt(h)], >= 0", ERROR_SIZE),
    "accel_bias_instability_ug": (fmi.UG, "accelerometer bias instability B [ug], >= 0", ERROR_SIZE),
    "accel_rrw_ug_rt_h": (fmi.UG_RT_H, "accelerometer (acceleration) random walk K [ug/sqrt(h)], >= 0", ERROR_SIZE),
    "bias_instability_tau_min_s": (fmi.S, "shortest correlation time of the bias-instability model [s], > 0",
                                   positive()),
    "bias_instability_tau_max_s": (fmi.S, "longest correlation time of the bias-instability model [s], >= tau_min",
                                   positive(why="at least bias_instability_tau_min_s, checked when the block is built")),
    "gyro_dead_band_deg_h": (fmi.DEG_H, "gyro dead band [deg/h], >= 0 (0: off)", ERROR_SIZE),
    "gyro_threshold_deg_h": (fmi.DEG_H, "gyro threshold [deg/h], >= 0 (0: off)", ERROR_SIZE),
    "accel_dead_band_ug": (fmi.UG, "accelerometer dead band [ug], >= 0 (0: off)", ERROR_SIZE),
    "accel_threshold_ug": (fmi.UG, "accelerometer threshold [ug], >= 0 (0: off)", ERROR_SIZE),
    "gyro_lsb_rad": (fmi.RAD, "angle increment resolution (LSB) [rad], >= 0 (0: not quantised)",
                     non_negative(1.0, "an increment's resolution, below a radian")),
    "accel_lsb_m_s": (fmi.M_S, "velocity increment resolution (LSB) [m/s], >= 0 (0: not quantised)",
                      non_negative(100.0, "an increment's resolution, below 100 m/s")),
    "quantiser_residue_drawn": (None, "the quantisers' residues at the start: false 0 (the ISA starts with the run), "
                                      "true drawn uniform in +-LSB/2 per axis and run (an ISA running before the "
                                      "hand-over)", boolean()),
    "gyro_range_deg_s": (fmi.DEG_S, "gyro measurement range (saturation) [deg/s], > 0", positive()),
    "accel_range_g": (fmi.G, "accelerometer measurement range (saturation) [g], > 0", positive()),
    "failure_mode": (None, "failure injected: none | stuck | bias_step | noise_burst | dropout",
                     one_of(*FAILURE_MODES)),
    "failure_sensor": (None, "failed triad: gyro | accel", one_of(*FAILURE_SENSORS)),
    "failure_axis": (None, "failed axis: 1, 2, 3 (x, y, z) or 0 (all)", one_of(0, 1, 2, 3)),
    "failure_time_s": (fmi.S, "failure onset [s]", real()),
    "failure_duration_s": (fmi.S, "failure duration [s] (0: until the end)", non_negative()),
    "failure_magnitude": (FAILURE_MAGNITUDE, "bias step, or noise-burst standard deviation per sample, of the failed "
                                             "triad: rad/s for the gyros, m/s2 for the accelerometers "
                                             "[rad/s or m/s2]",
                          real(-1e4, 1e4, "rad/s or m/s2: beyond any sensor's range")),
    "preset": (None, "ISA preset the parameters start from (imu_fmu/presets/<preset>.ssv); changed parameters "
                     "override it", one_of(*_preset_files())),
    "seed": (None, "run seed: the FMU draws from component_seed(seed, instance name) (insfmu.fmi.seeding)", SEED),
}


def parameter_declarations() -> dict[str, tuple[fmi.Unit | None, str]]:
    """Parameter name → (unit of a Real or None, description), for the model description
    and the docs: the coefficients' four Reals in the coefficient's unit (per degC^k for
    the temperature coefficients), its flag, then the other parameters."""
    declarations: dict[str, tuple[fmi.Unit | None, str]] = {}
    for c in COEFFICIENTS:
        unit = c.unit.name
        declarations[c.name] = (c.unit, f"{c.description}: calibrated value at T_ref [{unit}]")
        declarations[c.name + "_uncertainty"] = (
            c.unit, f"{c.name}: calibration uncertainty, half-width of the uniform draw [{unit}]")
        declarations[c.name + "_corrected"] = (None, f"{c.name}: corrected by the navigation side (SensorCorrection)")
        for k in (1, 2, 3):
            per = c.unit / fmi.PER_DEGC ** k
            declarations[f"{c.name}_t{k}"] = (per, f"{c.name}: temperature coefficient of (T-T_ref)^{k} [{per.name}]")
    return {**declarations, **{name: (unit, text) for name, (unit, text, _) in _DECLARATIONS.items()}}


def parameter_domains() -> dict[str, Domain]:
    """Parameter name → domain (:mod:`insfmu.fmi.domains`), in the order of
    :func:`parameter_declarations`: a coefficient's from its :data:`COEFFICIENT_BOUND`,
    the others' from :data:`_DECLARATIONS`."""
    domains: dict[str, Domain] = {}
    for c in COEFFICIENTS:
        domains[c.name] = COEFFICIENT
        domains[c.name + "_uncertainty"] = UNCERTAINTY
        domains[c.name + "_corrected"] = boolean()
        for k in (1, 2, 3):
            domains[f"{c.name}_t{k}"] = COEFFICIENT
    return {**domains, **{name: declared[2] for name, declared in _DECLARATIONS.items()}}


def fmu_parameters() -> dict[str, tuple[float | int | bool | str, str, fmi.Unit | None]]:
    """The ISA parameters of an FMU: ``preset``, ``seed`` and every parameter of the
    default preset, name → (start value, description, unit) (``Ports.parameters()``)."""
    declarations = parameter_declarations()
    values = {"preset": DEFAULT_PRESET, "seed": 0, **default_parameters()}
    return {name: (value, declarations[name][1], declarations[name][0]) for name, value in values.items()}


def preset_names() -> tuple[str, ...]:
    """The ISA presets available (file stems in :data:`PRESETS_DIR`, ``mount_*`` excluded)."""
    return _preset_files()


def preset_path(name: str) -> Path:
    """The file of preset ``name``; ValueError naming the valid presets if there is none."""
    if name not in preset_names():
        raise ValueError(f"sensor parameter preset={name!r}: unknown preset; valid presets are "
                         f"{', '.join(preset_names())} (files in {PRESETS_DIR})")
    return PRESETS_DIR / f"{name}.ssv"


def read_preset(name: str) -> dict:
    """A fresh copy of preset ``name``'s values."""
    return read_parameter_set(preset_path(name))


def default_parameters() -> dict:
    """A fresh copy of the default preset (the FMU's start values)."""
    return read_preset(DEFAULT_PRESET)


def resolve_parameters(parameters: Mapping) -> dict:
    """The effective ISA parameters: the named preset overridden by every parameter given.

    Raises ValueError for an unknown preset or an unknown parameter name.
    """
    name = parameters.get("preset", DEFAULT_PRESET)
    base = read_preset(name)
    unknown = sorted(set(parameters) - set(base) - set(NOT_IN_PRESETS))
    if unknown:
        raise ValueError(f"unknown sensor parameter(s) {', '.join(unknown)}; the valid names are those of "
                         f"{preset_path(DEFAULT_PRESET)}")
    for key, value in parameters.items():
        if key in NOT_IN_PRESETS:
            continue
        base[key] = value
    return base
