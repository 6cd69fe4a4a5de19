"""Trajectory → Mount → ImuSensor through the master: with every error off the sensor
outputs the truth increments bit for bit; two ISAs draw independently and a scenario
repeats bit for bit; the non-rigid mount and the Jacobi start run; bad parameters and a
wrong step are reported at the FMU boundary."""
import numpy as np
import pytest
from conftest import component, scenario

from insfmu.cosim.master import SimulationError, run

SIGNALS = ("f_b", "omega_ib_b", "domega_ib_b", "theta_b", "nu_b")


def chain_links(imus=("Imu",), mount="Mount"):
    links = [f"Trajectory.{s}[{k}] -> {mount}.{s}_in[{k}]" for s in SIGNALS for k in (1, 2, 3)]
    links.append(f"Trajectory.t -> {mount}.t_in")
    for imu in imus:
        links += [f"{mount}.{s}[{k}] -> {imu}.{s}[{k}]" for s in SIGNALS for k in (1, 2, 3)]
        links.append(f"{mount}.t -> {imu}.t_in")
    return links


def columns(result, name):
    return np.column_stack([result.column(f"{name}[{k}]") for k in (1, 2, 3)])


def chain(fmus, imu_parameters=None, mount_parameters=None, motion="coning", stop="1", imus=("Imu",), **kwargs):
    components = [component(fmus, "Trajectory", "Trajectory", "0.005", {"motion": motion}),
                  component(fmus, "Mount", "Mount", "0.005", mount_parameters or {})]
    components += [component(fmus, name, "ImuSensor", "0.005", dict(imu_parameters or {})) for name in imus]
    return scenario(components, chain_links(imus), stop, **kwargs)


def test_ideal_chain_outputs_the_truth_increments_bit_for_bit(product_fmus):
    result = run(chain(product_fmus, {"preset": "ideal"}, stop="2"))
    for signal in SIGNALS:
        assert np.array_equal(columns(result, f"Mount.{signal}"), columns(result, f"Trajectory.{signal}")), signal
    theta, nu = columns(result, "Trajectory.theta_b"), columns(result, "Trajectory.nu_b")
    assert np.array_equal(columns(result, "Imu.dtheta")[1:], np.diff(theta, axis=0))
    assert np.array_equal(columns(result, "Imu.dv")[1:], np.diff(nu, axis=0))
    assert np.array_equal(result.column("Imu.t"), result.column("Trajectory.t"))  # the epoch passed on
    assert np.allclose(result.column("Imu.t"), result.time, rtol=0, atol=1e-12)
    assert result.column("Imu.valid")[1:].all() and not result.column("Imu.saturated").any()
    assert np.abs(columns(result, "Imu.omega_meas")[1:] - np.diff(theta, axis=0) / 0.005).max() < 1e-12


def test_two_isas_draw_independently_and_the_scenario_repeats_bit_for_bit(product_fmus):
    """quasar3000 without quantisation (its LSBs hide a static ISA's errors): the two
    instances get different seeds, hence different calibration draws and noise."""
    unquantised = {"gyro_lsb_rad": 0.0, "accel_lsb_m_s": 0.0}
    s = chain(product_fmus, unquantised, motion="stationary", stop="0.5", imus=("ImuA", "ImuB"), seed=42)
    first, second = run(s), run(s)
    assert np.array_equal(first.values, second.values)
    a, b = columns(first, "ImuA.omega_meas"), columns(first, "ImuB.omega_meas")
    assert not np.any(a[1:] == b[1:])
    assert not np.any(columns(first, "ImuA.f_meas")[1:] == columns(first, "ImuB.f_meas")[1:])
    other = run(chain(product_fmus, unquantised, motion="stationary", stop="0.5", imus=("ImuA", "ImuB"), seed=43))
    assert not np.any(columns(other, "ImuA.omega_meas")[1:] == a[1:])
    # at rest on the Earth: the Earth rate, within the default ISA's errors (< 1 deg/h over 0.5 s)
    truth = columns(first, "Trajectory.omega_ib_b")[1:]
    assert np.all(np.abs(a.mean(axis=0) - truth.mean(axis=0)) < np.radians(1.0) / 3600)
    assert np.all(np.abs(a[1:] - truth).max(axis=0) < np.radians(2.616 + 0.1) / 3600)


def test_non_rigid_mount_at_rest_keeps_the_specific_force(product_fmus):
    result = run(chain(product_fmus, {"preset": "ideal"}, {"rigid": False, "linear_natural_frequency_hz": 20.0},
                       motion="stationary", stop="0.5"))
    assert np.allclose(columns(result, "Mount.f_b"), columns(result, "Trajectory.f_b"), rtol=1e-9, atol=1e-9)
    assert np.allclose(columns(result, "Imu.dv")[1:], np.diff(columns(result, "Trajectory.nu_b"), axis=0),
                       rtol=1e-9, atol=1e-12)


def test_jacobi_start_has_no_new_sample_then_the_increments_lag(product_fmus):
    result = run(chain(product_fmus, {"preset": "ideal"}, stop="0.1"), jacobi=True)
    valid = result.column("Imu.valid")
    assert not valid[:3].any() and valid[3:].all()  # two ticks to cross Trajectory → Mount → Imu
    theta = columns(result, "Trajectory.theta_b")
    assert np.array_equal(columns(result, "Imu.dtheta")[3:], np.diff(theta, axis=0)[:-2])
    assert np.array_equal(result.column("Imu.t")[3:], result.column("Trajectory.t")[1:-2])


def test_unknown_preset_is_reported_at_initialisation(product_fmus):
    with pytest.raises(SimulationError, match=r"(?s)'Imu': fmi2ExitInitializationMode.*Imu.preset = 'warp': give one of 'ariane5_class'"):
        run(chain(product_fmus, {"preset": "warp"}, stop="0.01"))


def test_bad_mount_damping_is_reported_at_initialisation(product_fmus):
    with pytest.raises(SimulationError, match=r"(?s)'Mount': fmi2ExitInitializationMode.*Mount.linear_damping_ratio = -1\.0: give a finite number in \(0, inf\)"):
        run(chain(product_fmus, {}, {"linear_damping_ratio": -1.0}, stop="0.01"))


def test_a_step_off_the_sample_rate_is_refused(product_fmus):
    s = scenario([component(product_fmus, "Trajectory", "Trajectory", "0.01", {"motion": "stationary"}),
                  component(product_fmus, "Mount", "Mount", "0.01"),
                  component(product_fmus, "Imu", "ImuSensor", "0.01")], chain_links(), "0.05")
    with pytest.raises(SimulationError, match=r"(?s)'Imu': fmi2DoStep.*differs from the sample period"):
        run(s)
