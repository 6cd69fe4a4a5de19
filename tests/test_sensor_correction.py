"""SensorCorrection: the correction inverts the ImuSensor's output models (every
deterministic term on, perfect calibration) over the Aldebaran ascent; a term flagged not
corrected passes through; the non-convergence flag; dual ISA averaging, failure detection
and isolation; bad parameters; the FMU in a Trajectory → ImuSensor → SensorCorrection
chain through the master."""
import numpy as np
import pytest
from conftest import component, scenario, step_correction, step_flat_and_separate

from imu_fmu import units
from imu_fmu.accelerometer_model import accel_error
from imu_fmu.calibration import ACCEL_LAYOUT, GYRO_LAYOUT
from imu_fmu.gyro_model import gyro_rate_error
from imu_fmu.imu_sensor import ImuSensorBlock
from insfmu.cosim.master import SimulationError, run
from nav_fmu.sensor_correction import SensorCorrectionBlock
from trajectory_fmu.trajectory import TrajectoryBlock

#: every deterministic term of both models on, with temperature laws (datasheet units)
EVERY_TERM = dict(
    gyro_bias_deg_h=10.0, gyro_bias_deg_h_t1=0.5, gyro_bias_deg_h_t2=0.01, gyro_scale_factor_ppm=500.0,
    gyro_scale_factor_ppm_t1=5.0, gyro_scale_factor_asymmetry_ppm=100.0, gyro_k2_ppm_per_deg_s=5.0,
    gyro_k3_ppm_per_deg_s2=0.5, gyro_misalignment_urad=300.0, gyro_g_sensitivity_deg_h_per_g=1.0,
    gyro_g2_sensitivity_deg_h_per_g2=0.1, gyro_anisoinertia_deg_h_per_deg_s2=0.5,
    accel_bias_ug=1000.0, accel_bias_ug_t1=10.0, accel_scale_factor_ppm=300.0, accel_scale_factor_asymmetry_ppm=50.0,
    accel_k2_ug_per_g2=20.0, accel_k3_ug_per_g3=2.0, accel_misalignment_hinge_urad=200.0,
    accel_misalignment_pendulum_urad=150.0, accel_cross_coupling_ug_per_g2=30.0,
    accel_angular_acceleration_sensitivity=1e-4, accel_angular_rate_sensitivity=1e-3)
HINGE = np.array([2, 0, 1])


def perfect(rate_hz=200.0, **changes):
    """The ``ideal`` preset (uncertainties zero, every term corrected, no noise, no
    quantisation, no temperature error) with every deterministic term on, the temperature
    read every sample (so that the measured temperature is the true one)."""
    return {"preset": "ideal", "sample_rate_hz": rate_hz, "temperature_rate_hz": rate_hz, **EVERY_TERM, **changes}


def run_blocks(motion, isa, correction, n, dt, isas=None):
    """Trajectory → ImuSensor(s) → SensorCorrection at block level for n samples; per sample
    the truth increments, mean rates, the corrected outputs and each ISA's raw outputs."""
    trajectory = TrajectoryBlock({"motion": motion})
    isas = isas or [ImuSensorBlock(isa)]
    block = SensorCorrectionBlock({**isa, **correction})
    o = trajectory.outputs_at_start(0.0)
    for imu in isas:
        imu.start(0.0, o["theta_b"], o["nu_b"], o["omega_ib_b"])
    block.start(0.0)
    theta, nu = o["theta_b"].copy(), o["nu_b"].copy()
    rows = []
    for k in range(n):
        t = (k + 1) * dt
        o = trajectory.step(k * dt, dt)
        raw = [{name: v.copy() for name, v in imu.step(t, o["theta_b"], o["nu_b"], o["omega_ib_b"]).items()}
               for imu in isas]
        out = step_correction(block, t, [r["dtheta"] for r in raw], [r["dv"] for r in raw],
                              [r["temperature_measured"] for r in raw], [r["saturated"] for r in raw],
                              [r["valid"] for r in raw])
        rows.append({"dtheta_true": (o["theta_b"] - theta)[0], "dv_true": (o["nu_b"] - nu)[0],
                     **{name: v[0].copy() for name, v in out.items()},
                     **{f"{name}_{u + 1}": r[name][0] for u, r in enumerate(raw) for name in ("dtheta", "dv")}})
        theta, nu = o["theta_b"].copy(), o["nu_b"].copy()
    return {name: np.array([r[name] for r in rows]) for name in rows[0]}


def test_correction_inverts_the_sensor_model_over_the_aldebaran_ascent():
    """0–150 s at 100 Hz (free fall, stage-1 ignition, both stage-1 and stage-2 burns, the
    separations, the coast, the stage-3 ignition, the heating bump): the recovered
    increments are the truth within the solver's bound tol·(1 + |x_m|)·Δt, except for the
    angular-acceleration term, whose rate change Δω the correction estimates from its own
    recovered rates (module docstring): that residual is predicted exactly from the truth."""
    dt, tol = 0.01, 1e-12
    r = run_blocks("aldebaran", perfect(100.0), {"tolerance": tol}, 15000, dt)
    assert r["converged"].all() and r["iterations"].max() <= 4
    raw_error = np.abs(r["dtheta_1"] - r["dtheta_true"]).max()
    assert raw_error > 1e-5  # the errors are there to remove

    w_true = r["dtheta_true"] / dt
    d_w = np.zeros_like(w_true)  # the estimate of Δω from the mean rates
    d_w[1] = w_true[1] - w_true[0]
    d_w[2:] = 1.5 * (w_true[2:] - w_true[1:-1]) - 0.5 * (w_true[1:-1] - w_true[:-2])
    trajectory = TrajectoryBlock({"motion": "aldebaran"})
    omega = [trajectory.outputs_at_start(0.0)["omega_ib_b"][0].copy()]
    for k in range(15000):
        omega.append(trajectory.step(k * dt, dt)["omega_ib_b"][0].copy())
    w_exact = np.diff(np.array(omega), axis=0)  # Δω over each sample, from the truth's instantaneous rate
    p_residual = EVERY_TERM["accel_angular_acceleration_sensitivity"] * (w_exact - d_w)[:, HINGE]

    bound_v = tol * (1 + np.abs(r["dv_1"] / dt).max(axis=1, keepdims=True)) * dt
    dv_error = r["dv_b"] - r["dv_true"]
    assert np.abs(p_residual).max() > 1e-7  # the estimated term does leave a residual (at the shocks)
    # to first order: the residual of one axis reaches the others through the misalignments and
    # cross-couplings, and is scaled by the slope of the corrected model (1 + K1 + 2·K2·f + ...: a few
    # 1e-3 at the 40-56 g of the ignitions' first milliseconds)
    slope = 2e-2 * np.abs(p_residual).max(axis=1, keepdims=True)
    assert np.all(np.abs(dv_error - p_residual) <= bound_v + slope)
    # the residual reaches the gyros through the g- and g²-sensitivities only
    g1 = EVERY_TERM["gyro_g_sensitivity_deg_h_per_g"] * units.DEG_H / units.G0
    g2 = EVERY_TERM["gyro_g2_sensitivity_deg_h_per_g2"] * units.DEG_H / units.G0 ** 2
    df = np.abs(p_residual).max(axis=1) / dt
    f = np.abs(r["dv_true"] / dt).max(axis=1)
    coupling = (3 * g1 + 6 * g2 * (2 * f + df)) * df * dt
    bound_theta = tol * (1 + np.abs(r["dtheta_1"] / dt).max(axis=1)) * dt + coupling
    assert np.all(np.abs(r["dtheta_b"] - r["dtheta_true"]).max(axis=1) <= bound_theta)
    quiet = np.abs(p_residual).max(axis=1) < 1e-15  # away from the rate changes: the solver bound itself
    assert quiet.sum() > 10000
    assert np.all(np.abs(r["dtheta_b"] - r["dtheta_true"]).max(axis=1)[quiet] <= 2 * bound_theta[quiet])
    assert np.all(np.abs(dv_error).max(axis=1)[quiet] <= 2 * bound_v[quiet, 0])


def test_a_term_flagged_not_corrected_passes_through_unchanged():
    """Gyro scale factor and g-sensitivity, accelerometer K2 and cross-coupling flagged not
    corrected, the biases (with temperature laws) corrected: the output error is each
    model's own not-corrected terms, evaluated independently at the true inputs. (With
    corrected terms that depend on the inputs the left-over error is the same to first
    order, mapped through the slope of the corrected model.)"""
    dt = 0.005
    isa = {"preset": "ideal", "temperature_rate_hz": 200.0, "gyro_bias_deg_h": 10.0, "gyro_bias_deg_h_t1": 0.5,
           "accel_bias_ug": 1000.0, "accel_bias_ug_t1": 10.0,
           "gyro_scale_factor_ppm": 500.0, "gyro_scale_factor_ppm_corrected": False,
           "gyro_g_sensitivity_deg_h_per_g": 20.0, "gyro_g_sensitivity_deg_h_per_g_corrected": False,
           "accel_k2_ug_per_g2": 50.0, "accel_k2_ug_per_g2_corrected": False,
           "accel_cross_coupling_ug_per_g2": 80.0, "accel_cross_coupling_ug_per_g2_corrected": False}
    r = run_blocks("sculling", isa, {}, 400, dt)
    w, f = r["dtheta_true"] / dt, r["dv_true"] / dt
    only = np.zeros((len(w), 3, 17))
    only[..., GYRO_LAYOUT["scale_factor"]] = 500.0 * units.PPM
    only[..., GYRO_LAYOUT["g_sensitivity"]] = 20.0 * units.DEG_H / units.G0
    expected_theta = gyro_rate_error(only, w, f) * dt
    only = np.zeros((len(w), 3, 11))
    only[..., ACCEL_LAYOUT["k2"]] = 50.0 * units.UG / units.G0 ** 2
    only[..., ACCEL_LAYOUT["cross_coupling"]] = 80.0 * units.UG / units.G0 ** 2
    expected_v = accel_error(only, f, w, np.zeros_like(w)) * dt
    assert np.abs(expected_theta).min() > 1e-9 and np.abs(expected_v).max() > 1e-7
    assert np.allclose(r["dtheta_b"] - r["dtheta_true"], expected_theta, rtol=1e-6, atol=1e-17)
    assert np.allclose(r["dv_b"] - r["dv_true"], expected_v, rtol=1e-6, atol=1e-15)
    # flagged corrected, the same terms are removed
    corrected = run_blocks("sculling", {k: v for k, v in isa.items() if not k.endswith("_corrected")}, {}, 400, dt)
    assert np.abs(corrected["dtheta_b"] - corrected["dtheta_true"]).max() < 1e-15
    assert np.abs(corrected["dv_b"] - corrected["dv_true"]).max() < 1e-13


def test_non_convergence_is_flagged_when_the_iterations_are_capped():
    """A strongly non-linear gyro (K3·ω² of order 10 at the motion's rates): two iterations
    do not reach the tolerance, forty do and give the truth back."""
    dt = 0.005
    isa = {"preset": "ideal", "gyro_k3_ppm_per_deg_s2": 1e4, "gyro_k2_ppm_per_deg_s": 1e3}
    capped = run_blocks("coning", isa, {"max_iterations": 2}, 20, dt)
    assert not capped["converged"].any() and (capped["iterations"] == 2).all()
    free = run_blocks("coning", isa, {"max_iterations": 40}, 20, dt)
    assert free["converged"].all() and free["iterations"].max() > 2
    assert np.abs(free["dtheta_b"] - free["dtheta_true"]).max() < 1e-13
    assert np.abs(free["dtheta_1"] - free["dtheta_true"]).max() > 1e-4


def _two_isas(failure_1=None, failure_2=None):
    """Two unquantised quasar3000 ISAs with different seeds (independent calibration draws and noise)."""
    base = {"gyro_lsb_rad": 0.0, "accel_lsb_m_s": 0.0}
    return [ImuSensorBlock({**base, **(failure_1 or {})}, seed=1), ImuSensorBlock({**base, **(failure_2 or {})}, seed=2)]


DUAL = {"n_units": 2, "disagreement_dtheta_rad": 1e-6, "disagreement_dv_m_s": 1e-4, "persistence_samples": 3}
ISA = {"gyro_lsb_rad": 0.0, "accel_lsb_m_s": 0.0}


def test_two_healthy_units_are_averaged():
    dt = 0.005
    r = run_blocks("coning", ISA, DUAL, 200, dt, isas=_two_isas())
    assert (r["units_used"] == 2).all() and not r["unit_failed_1"].any() and not r["unit_failed_2"].any()
    single = [run_blocks("coning", ISA, {}, 200, dt, isas=[isa]) for isa in _two_isas()]
    assert not np.array_equal(single[0]["dtheta_b"], single[1]["dtheta_b"])
    for name in ("dtheta_b", "dv_b"):
        assert np.allclose(r[name], 0.5 * (single[0][name] + single[1][name]), rtol=0, atol=1e-17)
    assert np.abs(r["dtheta_b"] - r["dtheta_true"]).max() < np.radians(3.0) / 3600 * dt


@pytest.mark.parametrize("failed, failure", [
    (2, {"failure_mode": "stuck", "failure_sensor": "gyro", "failure_axis": 2, "failure_time_s": 0.5}),
    (1, {"failure_mode": "bias_step", "failure_sensor": "accel", "failure_axis": 2, "failure_time_s": 0.5,
         "failure_magnitude": 0.5}),
    (2, {"failure_mode": "noise_burst", "failure_sensor": "accel", "failure_axis": 3, "failure_time_s": 0.5,
         "failure_magnitude": 0.5}),
])
def test_a_failed_unit_is_isolated_and_the_other_used(failed, failure):
    dt = 0.005
    isas = _two_isas(failure if failed == 1 else None, failure if failed == 2 else None)
    r = run_blocks("coning", ISA, DUAL, 300, dt, isas=isas)
    flag, other = r[f"unit_failed_{failed}"], r[f"unit_failed_{3 - failed}"]
    onset = round(0.5 / dt)
    assert not flag[:onset].any() and not other.any()
    detected = int(np.argmax(flag))
    assert onset <= detected < onset + 20 and flag[detected:].all()  # latched
    assert (r["units_used"][detected:] == 1).all()
    healthy = run_blocks("coning", ISA, {}, 300, dt, isas=[_two_isas()[2 - failed]])
    assert np.array_equal(r["dtheta_b"][detected:], healthy["dtheta_b"][detected:])
    assert np.array_equal(r["dv_b"][detected:], healthy["dv_b"][detected:])


def test_transient_checks_exclude_a_unit_for_the_sample_only():
    """A dropout of unit 1 (valid false) between 0.5 and 0.6 s: unit 2 alone, then both again."""
    dt = 0.005
    dropout = {"failure_mode": "dropout", "failure_sensor": "accel", "failure_axis": 0, "failure_time_s": 0.5,
               "failure_duration_s": 0.1}
    r = run_blocks("coning", ISA, DUAL, 200, dt, isas=_two_isas(dropout))
    failed = r["unit_failed_1"]
    assert failed[100:120].all() and not failed[:100].any() and not failed[121:].any()
    assert (r["units_used"][100:120] == 1).all() and (r["units_used"][121:] == 2).all()
    assert not r["unit_failed_2"].any()


@pytest.mark.parametrize("name, value, message", [
    ("n_units", 3, r"n_units=3: valid values are 1 and 2"),
    ("tolerance", 0.0, r"tolerance=0\.0 must be a finite number > 0"),
    ("max_iterations", 0, r"max_iterations=0 must be an Integer >= 1"),
])
def test_bad_parameters_are_refused(name, value, message):
    with pytest.raises(ValueError, match=message):
        SensorCorrectionBlock({name: value})


SIGNALS = ("theta_b", "nu_b", "omega_ib_b", "domega_ib_b", "f_b")


def test_fmu_chain_with_ideal_sensors_gives_back_the_truth_increments(product_fmus):
    links = [f"Trajectory.{s}[{k}] -> Imu.{s}[{k}]" for s in SIGNALS for k in (1, 2, 3)]
    links += ["Trajectory.t -> Imu.t_in", "Imu.t -> Correction.t_in", "Imu.temperature_measured -> Correction.temperature_1",
              "Imu.saturated -> Correction.saturated_1", "Imu.valid -> Correction.valid_1"]
    links += [f"Imu.{a}[{k}] -> Correction.{b}_1[{k}]" for a, b in (("dtheta", "dtheta"), ("dv", "dv")) for k in (1, 2, 3)]
    components = [component(product_fmus, "Trajectory", "Trajectory", "0.005", {"motion": "aldebaran"}),
                  component(product_fmus, "Imu", "ImuSensor", "0.005", {"preset": "ideal"}),
                  component(product_fmus, "Correction", "SensorCorrection", "0.005", {"preset": "ideal"})]
    result = run(scenario(components, links, "1"))
    theta = np.column_stack([result.column(f"Trajectory.theta_b[{k}]") for k in (1, 2, 3)])
    nu = np.column_stack([result.column(f"Trajectory.nu_b[{k}]") for k in (1, 2, 3)])
    dtheta = np.column_stack([result.column(f"Correction.dtheta_b[{k}]") for k in (1, 2, 3)])
    dv = np.column_stack([result.column(f"Correction.dv_b[{k}]") for k in (1, 2, 3)])
    assert np.array_equal(dtheta[1:], np.diff(theta, axis=0))
    assert np.array_equal(dv[1:], np.diff(nu, axis=0))
    assert np.array_equal(result.column("Correction.t"), result.column("Trajectory.t"))
    assert result.column("Correction.converged").all()
    assert (result.column("Correction.units_used")[1:] == 1).all()
    assert (result.column("Correction.iterations")[1:] == 1).all()


def test_fmu_reports_a_bad_parameter_at_initialisation(product_fmus):
    components = [component(product_fmus, "Correction", "SensorCorrection", "0.005", {"n_units": 3})]
    with pytest.raises(SimulationError, match=r"(?s)'Correction': fmi2ExitInitializationMode.*Correction.n_units = 3: give one of 1, 2"):
        run(scenario(components, (), "0.01"))


@pytest.mark.parametrize("correction", [{}, {**EVERY_TERM, "preset": "ideal"}, {**DUAL}])
def test_ports_step_the_same_with_flat_inputs_and_with_separate_arrays(correction):
    """The inputs of an FMU or the batch engine (views of flat float and bool arrays, stepped on
    in place) and a mapping of one array per input (copied into the adapter's own flat arrays)
    give the same outputs bit for bit, with repeated epochs (no new sample), dropouts and a
    failing unit 2; an epoch going back is refused."""
    from insfmu.fmi.ports import PortArrays
    from nav_fmu.ports import SensorCorrectionPorts

    n = 3
    flat = PortArrays(SensorCorrectionPorts.inputs, n)
    separate = {name: np.zeros_like(view) for name, view in flat.views.items()}
    adapters = [SensorCorrectionPorts(correction, set(correction), n, 0.0, None) for _ in range(2)]
    rng = np.random.default_rng(8)
    t = 0.0
    for k in range(60):
        v = flat.views
        for u in (1, 2):
            v[f"dtheta_{u}"][:] = rng.normal(size=(n, 3)) * 1e-3
            v[f"dv_{u}"][:] = rng.normal(size=(n, 3)) * 0.05
            v[f"temperature_{u}"][:] = 24.0 + rng.normal(size=n)
            v[f"saturated_{u}"][:] = rng.random(n) < 0.05
            v[f"valid_{u}"][:] = rng.random(n) > 0.05
        v["dv_2"][:, 0] += 1e-2 * (k > 30)
        t += 0.005 if k % 9 else 0.0
        v["t_in"][:] = t
        step_flat_and_separate(adapters, flat, separate, k == 0, t, 0.005)
        assert not adapters[0]._copied and adapters[1]._copied
        for kind in adapters[0].out.flat:
            assert np.array_equal(adapters[0].out.flat[kind], adapters[1].out.flat[kind])
    flat.views["t_in"][:] = t - 0.001
    for adapter, inputs in zip(adapters, (flat.views, {k: v.copy() for k, v in flat.views.items()})):
        with pytest.raises(ValueError, match=r"the input epoch t_in went back from .* s; connect the ImuSensor"):
            adapter.step(t, 0.005, inputs)
