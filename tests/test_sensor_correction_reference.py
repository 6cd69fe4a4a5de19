"""The SensorCorrection's kernel against its reference (nav_fmu/sensor_correction_reference.py),
which solves the same output models by scipy's root finder instead of block Newton-Raphson.

Every ISA preset, with the coefficients it corrects (calibration residuals and all), one
and two units, three runs, a motion whose rates and specific force vary (so that the
angular-acceleration estimate and the non-linear terms act), temperatures off the
reference, a sample a unit flags saturated and one it flags invalid. Tolerance: the
kernel stops when its residuals are below tol·(1 + |x_m|) (tol = 1e-12, the default),
so its increments are within that times Δt of the exact inverse: asserted to
2·tol·(1 + |x_m|)·Δt, per component."""
import numpy as np
import pytest

from imu_fmu.presets import preset_names
from nav_fmu.sensor_correction import SETTINGS, SensorCorrectionBlock
from nav_fmu.sensor_correction_reference import SensorCorrectionReference

from conftest import step_correction

H = 0.005
SAMPLES = 120
#: every corrected term of both output models on, with temperature laws, well above the
#: presets' values so that the non-linear terms and the angular acceleration count
FULL_MODEL = {"preset": "quasar3000", "gyro_scale_factor_asymmetry_ppm": 300.0, "gyro_k2_ppm_per_deg_s": 80.0,
              "gyro_k3_ppm_per_deg_s2": 5.0, "gyro_misalignment_urad": 800.0,
              "gyro_g_sensitivity_deg_h_per_g": 2.0, "gyro_g2_sensitivity_deg_h_per_g2": 0.5,
              "gyro_anisoinertia_deg_h_per_deg_s2": 1.0, "gyro_scale_factor_ppm_t2": 0.5,
              "accel_scale_factor_ppm": 200.0, "accel_scale_factor_asymmetry_ppm": 300.0, "accel_k2_ug_per_g2": 80.0,
              "accel_k3_ug_per_g3": 5.0, "accel_misalignment_hinge_urad": 800.0,
              "accel_misalignment_pendulum_urad": -600.0, "accel_cross_coupling_ug_per_g2": 60.0,
              "accel_angular_acceleration_sensitivity": 2e-3, "accel_angular_rate_sensitivity": 1e-3,
              "accel_bias_ug_t1": 10.0}
CONFIGURATIONS = [{"preset": name} for name in preset_names()] + [FULL_MODEL, {**FULL_MODEL, "gyro_optical": True}]


def _samples(n_units: int, n_runs: int, seed: int):
    """Raw increments (samples, units, N, 3) of a varying motion, temperatures, flags."""
    rng = np.random.default_rng(seed)
    t = (np.arange(SAMPLES) + 0.5)[:, None, None, None] * H
    rate = np.array([0.5, -0.3, 1.2]) + 0.8 * np.sin(6 * t + rng.uniform(0, 6, (1, 1, n_runs, 3)))
    force = np.array([25.0, 0.5, -9.0]) + 3.0 * np.cos(4 * t)
    noise = 1 + 1e-4 * rng.standard_normal((SAMPLES, n_units, n_runs, 6))
    dtheta, dv = rate * H * noise[..., :3], np.broadcast_to(force * H, rate.shape) * noise[..., 3:]
    temperature = 20.0 + 5.0 * rng.standard_normal((SAMPLES, n_units, n_runs))
    saturated = np.zeros((SAMPLES, n_units, n_runs), dtype=bool)
    valid = np.ones((SAMPLES, n_units, n_runs), dtype=bool)
    saturated[40, 0, 1], valid[70, n_units - 1, 2] = True, False
    return dtheta, dv, temperature, saturated, valid


@pytest.mark.parametrize("n_units", (1, 2))
@pytest.mark.parametrize("isa", CONFIGURATIONS, ids=lambda c: f"{c['preset']}{'-full' if len(c) > 2 else ''}"
                         f"{'-optical' if c.get('gyro_optical') else ''}")
def test_the_kernel_inverts_the_models_as_the_root_finder_does(isa, n_units):
    n_runs = 3
    block = SensorCorrectionBlock({**isa, "n_units": n_units}, n_runs)
    reference = SensorCorrectionReference(block)
    block.start(0.0)
    reference.start(0.0)
    dtheta, dv, temperature, saturated, valid = _samples(n_units, n_runs, seed=len(isa) + n_units)
    tol = SETTINGS["tolerance"]
    for k in range(SAMPLES):
        t = H * (k + 1)
        inputs = [list(x[k]) for x in (dtheta, dv, temperature, saturated, valid)]
        out = step_correction(block, t, *inputs)
        expected = reference.step(t, *inputs)
        for name, raw in (("dtheta_b", dtheta[k]), ("dv_b", dv[k])):
            bound = 2 * tol * (1 + np.max(np.abs(raw), axis=(0, 2)) / H) * H
            assert np.all(np.abs(out[name] - expected[name]) <= bound[:, None]), (k, name)
        assert np.array_equal(out["units_used"], expected["units_used"]), k
        assert np.all(out["converged"])
    assert not block.latched.any()     # healthy units: the isolation the reference leaves out never acted


def test_the_comparison_sees_a_missing_temperature_law():
    """The reference at the reference temperature (its thermal laws dropped) differs from
    the kernel beyond the bound where the corrected terms have temperature laws."""
    import nav_fmu.sensor_correction_reference as model

    block = SensorCorrectionBlock(FULL_MODEL, 3)
    reference = SensorCorrectionReference(block)
    block.start(0.0)
    reference.start(0.0)
    dtheta, dv, temperature, saturated, valid = _samples(1, 3, seed=2)
    original = model.coefficients_at_temperature
    model.coefficients_at_temperature = lambda bank, n, delta_t: original(bank, n, 0.0)
    try:
        inputs = [list(x[0]) for x in (dtheta, dv, temperature, saturated, valid)]
        out, expected = step_correction(block, H, *inputs), reference.step(H, *inputs)
    finally:
        model.coefficients_at_temperature = original
    bound = 2 * SETTINGS["tolerance"] * (1 + np.max(np.abs(dv[0])) / H) * H
    assert np.max(np.abs(out["dv_b"] - expected["dv_b"])) > bound
