"""The Mount's kernel (exact zero-order-hold discretisation) against its reference
(imu_fmu/mount_reference.py), which integrates the filter's differential equation with
scipy's DOP853 at each step.

Rigid of unit gain and of another gain, with and without vibration (a sine line and a
random PSD), filtered under-, critically and over-damped at 30 and 200 Hz, two runs with
their own parameters, steps of 5 ms and of varying length. Tolerance: DOP853 at
rtol 1e-13 leaves about 1e-13 of the state per step; over the 100 steps the two differ
by at most 1.8e-12 of the signal's scale (its largest value); asserted 1e-10, the rigid
mount to the bit."""
import numpy as np
import pytest

from imu_fmu.mount import MountBlock
from imu_fmu.mount_reference import MountReference

LINE = "120 0.3 x 0 10; 55 0.2 z 0 10"
PSD = {"vibration_psd": "20 0.001; 200 0.002", "vibration_psd_start_s": 0.0, "vibration_psd_end_s": 10.0,
       "vibration_psd_lines": 8}
CONFIGURATIONS = {
    "rigid": {},
    "rigid-gain-vibration": {"linear_gain": 0.98, "angular_gain": 1.01, "vibration_sine_lines": LINE, **PSD},
    "underdamped": {"rigid": False, "linear_natural_frequency_hz": 30.0, "linear_damping_ratio": 0.2,
                    "angular_natural_frequency_hz": 200.0, "angular_damping_ratio": 0.5},
    "critical-vibration": {"rigid": False, "linear_natural_frequency_hz": 200.0, "linear_damping_ratio": 1.0,
                           "angular_natural_frequency_hz": 30.0, "angular_damping_ratio": 1.0,
                           "linear_gain": 0.99, "vibration_sine_lines": LINE},
    "overdamped-per-run": {"rigid": False, "linear_natural_frequency_hz": np.array([[30.0], [60.0]]),
                           "linear_damping_ratio": 2.0, "angular_natural_frequency_hz": 100.0,
                           "angular_damping_ratio": np.array([[0.7], [1.5]])},
}


def _motion(t: float) -> tuple[np.ndarray, ...]:
    """f_b, ω, ω̇, θ = ∫ω, ν = ∫f of a motion (2 runs), closed form."""
    a = np.array([[1.0], [1.5]])
    f_b = np.array([9.8, 0.5, -2.0]) + a * np.array([np.sin(3 * t), np.cos(5 * t), np.sin(7 * t)])
    nu = np.array([9.8, 0.5, -2.0]) * t + a * np.array([(1 - np.cos(3 * t)) / 3, np.sin(5 * t) / 5,
                                                       (1 - np.cos(7 * t)) / 7])
    omega = 0.1 * a * np.array([np.cos(2 * t), np.sin(4 * t), 1.0 + 0 * t])
    domega = 0.1 * a * np.array([-2 * np.sin(2 * t), 4 * np.cos(4 * t), 0 * t])
    theta = 0.1 * a * np.array([np.sin(2 * t) / 2, (1 - np.cos(4 * t)) / 4, t])
    return f_b, omega, domega, theta, nu


@pytest.mark.parametrize("variable", (False, True), ids=("fixed-step", "variable-step"))
@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_the_kernel_filters_as_the_integrated_equation_does(name, variable):
    block = MountBlock(CONFIGURATIONS[name], 2, seed=[3, 4])
    reference = MountReference(block)
    out, expected = block.start(0.0, *_motion(0.0)), reference.start(0.0, *_motion(0.0))
    rng = np.random.default_rng(1)
    steps = 0.005 * (rng.uniform(0.5, 1.5, 100) if variable else np.ones(100))
    worst = {}
    for t in np.cumsum(steps):
        out, expected = block.step(t, *_motion(t)), reference.step(t, *_motion(t))
        for key, value in expected.items():
            worst[key] = max(worst.get(key, 0.0), np.max(np.abs(out[key] - value)))
            scale = max(worst.get(key + " scale", 0.0), np.max(np.abs(value)))
            worst[key + " scale"] = scale
    for key in expected:
        if block.rigid:
            assert worst[key] == 0.0, key
        else:
            assert worst[key] <= 1e-10 * worst[key + " scale"], (key, worst[key], worst[key + " scale"])


def test_the_comparison_sees_a_changed_damping():
    """A reference 1 % off in ζ differs from the kernel beyond the tolerance."""
    block = MountBlock(CONFIGURATIONS["underdamped"], 2)
    reference = MountReference(block)
    reference.damping = reference.damping * 1.01
    block.start(0.0, *_motion(0.0))
    reference.start(0.0, *_motion(0.0))
    for t in 0.005 * np.arange(1, 41):
        out, expected = block.step(t, *_motion(t)), reference.step(t, *_motion(t))
    assert np.max(np.abs(out["f_b"] - expected["f_b"])) > 1e-10 * np.max(np.abs(expected["f_b"]))
