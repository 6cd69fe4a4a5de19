"""Mount block: the second-order transfer function against its closed forms, the rigid
pass-through bit for bit, the vibration environment's exact integrals and PSD level, and
bad parameters."""
import math

import numpy as np
import pytest
from conftest import step_flat_and_separate

from imu_fmu.mount import MountBlock, discretise, step_response
from imu_fmu.units import G0
from imu_fmu.vibration import VibrationEnvironment, parse_psd, psd_area
from insfmu.numerics.random_streams import RandomStreams

ZERO = np.zeros(3)


def _step_input(block, n, dt, level=1.0):
    """Unit step at t = 0 on f_b (and ω) from rest: the integrals grow by level·dt a step."""
    block.start(0.0, ZERO, ZERO, ZERO, ZERO, ZERO)
    u = np.full(3, level)
    rows = []
    for k in range(1, n + 1):
        o = block.step(k * dt, u, u, ZERO, u * (k * dt), u * (k * dt))
        rows.append({name: value[0].copy() for name, value in o.items()})
    return rows


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_step_response_overshoot_and_dc_gain(zeta):
    """Overshoot of an underdamped second order: exp(−πζ/√(1−ζ²)); final value K. A step is
    held exactly by the zero-order hold, so the samples are the continuous response."""
    gain, fn, dt = 2.5, 10.0, 2e-4
    block = MountBlock({"rigid": False, "linear_gain": gain, "linear_natural_frequency_hz": fn,
                        "linear_damping_ratio": zeta, "angular_gain": gain, "angular_natural_frequency_hz": fn,
                        "angular_damping_ratio": zeta})
    rows = _step_input(block, 5000, dt)  # 1 s, ten periods
    t = dt * np.arange(1, len(rows) + 1)
    y = np.array([r["f_b"][0] for r in rows])
    analytic = step_response(gain, 2 * math.pi * fn, zeta, t)
    assert np.abs(y - analytic).max() < 1e-12 * gain
    overshoot = y.max() / gain - 1
    assert overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), rel=1e-3)
    assert y[-1] == pytest.approx(gain, rel=1e-4)
    w = np.array([r["omega_ib_b"][2] for r in rows])
    assert np.array_equal(w, np.array([r["f_b"][2] for r in rows]))  # same filter on both channels


def test_output_integrals_are_the_integrals_of_the_filtered_signals():
    """θ_out = ∫y dt exactly: for the step, ∫y = K[t − 2ζ/ωn + e^(−ζωn t)(2ζ/ωn cos ωd t +
    (2ζ²−1)/ωd sin ωd t)]; dω_out is dy/dt (the state ẏ)."""
    gain, fn, zeta, dt = 1.0, 5.0, 0.3, 1e-3
    block = MountBlock({"rigid": False, "linear_natural_frequency_hz": fn, "linear_damping_ratio": zeta,
                        "angular_natural_frequency_hz": fn, "angular_damping_ratio": zeta})
    rows = _step_input(block, 3000, dt)
    t = dt * np.arange(1, 3001)
    wn = 2 * math.pi * fn
    wd = wn * math.sqrt(1 - zeta ** 2)
    integral = gain * (t - 2 * zeta / wn + np.exp(-zeta * wn * t)
                       * (2 * zeta / wn * np.cos(wd * t) + (2 * zeta ** 2 - 1) / wd * np.sin(wd * t)))
    assert np.abs(np.array([r["theta_b"][0] for r in rows]) - integral).max() < 1e-12
    assert np.abs(np.array([r["nu_b"][1] for r in rows]) - integral).max() < 1e-12
    derivative = gain * wn / math.sqrt(1 - zeta ** 2) * np.exp(-zeta * wn * t) * np.sin(wd * t)
    assert np.abs(np.array([r["domega_ib_b"][0] for r in rows]) - derivative).max() < 1e-9 * wn


def test_mount_starts_in_steady_state_and_keeps_the_input_integral():
    """Constant inputs from the start: outputs equal them (no start transient), and the
    filtered integrals follow the inputs' integrals (DC gain 1 on the integrals)."""
    block = MountBlock({"rigid": False})
    f, w = np.array([0.1, -9.8, 3.0]), np.array([0.01, 0.02, -0.03])
    block.start(0.0, f, w, ZERO, ZERO, ZERO)
    for k in range(1, 201):
        o = block.step(k * 0.005, f, w, ZERO, w * k * 0.005, f * k * 0.005)
    assert np.allclose(o["f_b"][0], f, rtol=1e-12, atol=1e-12)
    assert np.allclose(o["nu_b"][0], f * 1.0, rtol=1e-12)
    assert np.allclose(o["theta_b"][0], w * 1.0, rtol=1e-12)


def test_discretisation_matches_the_matrix_exponential():
    from scipy.linalg import expm
    ad, bd = discretise(1.3, 40.0, 0.6, 0.005)
    a = np.array([[0, 1, 0], [-1600.0, -48.0, 0], [1, 0, 0]])
    b = np.array([0, 1.3 * 1600.0, 0])
    big = expm(np.block([[a, b[:, None]], [np.zeros((1, 4))]]) * 0.005)
    assert np.allclose(ad, big[:3, :3], rtol=1e-13, atol=1e-15)
    assert np.allclose(bd, big[:3, 3], rtol=1e-13, atol=1e-15)


def test_rigid_default_passes_everything_through_bit_for_bit():
    rng = np.random.default_rng(1)
    block = MountBlock({})
    inputs = rng.normal(size=(5, 3)) * np.array([9.8, 0.1, 1.0, 5.0, 50.0])[:, None]
    out = block.start(0.0, *inputs)
    for name, value in zip(("f_b", "omega_ib_b", "domega_ib_b", "theta_b", "nu_b"), inputs):
        assert np.array_equal(out[name][0], value)
    for k in range(1, 20):
        inputs = rng.normal(size=(5, 3))
        out = block.step(k * 0.005, *inputs)
        for name, value in zip(("f_b", "omega_ib_b", "domega_ib_b", "theta_b", "nu_b"), inputs):
            assert np.array_equal(out[name][0], value), name
        assert out["t"][0] == k * 0.005


def test_rigid_gain_scales_signals_and_integrals():
    block = MountBlock({"linear_gain": 0.9, "angular_gain": 1.1})
    block.start(0.0, *np.zeros((5, 3)))
    out = block.step(0.01, np.ones(3), np.ones(3), np.ones(3), 2 * np.ones(3), 3 * np.ones(3))
    assert np.allclose(out["f_b"], 0.9) and np.allclose(out["nu_b"], 2.7)
    assert np.allclose(out["omega_ib_b"], 1.1) and np.allclose(out["theta_b"], 2.2)


def test_sine_line_value_and_exact_integral():
    """A line A sin(2πft + φ) on its axis inside its window; ∫ is the closed form, exact for any step."""
    streams = RandomStreams(4, 1, ("vibration",))
    vib = VibrationEnvironment("55 0.5 y 1.0 2.0", "", 0.0, 0.0, 1, 1, streams)
    phase = vib.phase[0, 0]
    w, amplitude = 2 * math.pi * 55, 0.5 * G0
    assert vib.value(1.5)[0] == pytest.approx([0, amplitude * math.sin(w * 1.5 + phase), 0], abs=1e-12)
    assert np.all(vib.value(0.5) == 0) and np.all(vib.value(2.5) == 0)
    total = vib.integral(0.0, 3.0)[0, 1]
    closed = amplitude / w * (math.cos(w * 1.0 + phase) - math.cos(w * 2.0 + phase))
    assert total == pytest.approx(closed, abs=1e-12)
    pieces = sum(vib.integral(k * 0.0037, (k + 1) * 0.0037)[0, 1] for k in range(811))  # steps that do not fit
    assert pieces == pytest.approx(closed, abs=1e-12)


def test_random_vibration_rms_follows_the_psd_area():
    """NASA GEVS workmanship PSD (20 Hz 0.01, 80–500 Hz 0.04, 2000 Hz 0.01 g²/Hz): area
    46.0 g², 6.8 g rms; the random-phase multisine has that rms on each axis."""
    table = "20 0.01; 80 0.04; 500 0.04; 2000 0.01"
    f, s = parse_psd(table)
    assert math.sqrt(psd_area(f, s)) == pytest.approx(6.78, abs=0.01)
    streams = RandomStreams(9, 1, ("vibration",))
    vib = VibrationEnvironment("", table, 0.0, 10.0, 400, 1, streams)
    t = np.arange(0, 4.0, 1 / 20000)
    samples = np.array([vib.value(x)[0] for x in t[::4]])
    rms = np.sqrt(np.mean(samples ** 2, axis=0)) / G0
    assert rms == pytest.approx(np.full(3, 6.78), rel=0.05)
    assert np.sqrt(np.sum(vib.amplitude[0] ** 2 / 2) / 3) / G0 == pytest.approx(6.78, rel=0.02)


def test_vibration_enters_before_the_filter_and_its_integral_stays_exact():
    """Rigid mount with a line: f_b gets the line, ν_b its exact integral."""
    block = MountBlock({"vibration_sine_lines": "10 1.0 z 0 100"}, seed=3)
    block.start(0.0, *np.zeros((5, 3)))
    for k in range(1, 101):
        out = block.step(k * 0.01, *np.zeros((5, 3)))
    phase = block.vibration.phase[0, 0]
    w = 2 * math.pi * 10
    assert out["f_b"][0, 2] == pytest.approx(G0 * math.sin(w * 1.0 + phase), abs=1e-12)
    assert out["nu_b"][0, 2] == pytest.approx(G0 / w * (math.cos(phase) - math.cos(w * 1.0 + phase)), abs=1e-12)
    assert out["f_b"][0, 0] == 0 and out["nu_b"][0, 1] == 0


def test_same_seed_same_phases_different_seed_different_phases():
    a = MountBlock({"vibration_psd": "20 0.01; 2000 0.01"}, seed=1).vibration
    b = MountBlock({"vibration_psd": "20 0.01; 2000 0.01"}, seed=1).vibration
    c = MountBlock({"vibration_psd": "20 0.01; 2000 0.01"}, seed=2).vibration
    assert np.array_equal(a.phase, b.phase) and np.array_equal(a.omega, b.omega)
    assert not np.array_equal(a.phase, c.phase)


@pytest.mark.parametrize("parameters, message", [
    ({"rigid": False, "linear_damping_ratio": 0.0}, r"linear_damping_ratio=0\.0 must be > 0"),
    ({"angular_damping_ratio": -0.5}, r"angular_damping_ratio=-0\.5 must be > 0"),
    ({"linear_natural_frequency_hz": 0.0}, r"linear_natural_frequency_hz=0\.0 must be > 0"),
    ({"vibration_sine_lines": "55 0.5 q 0 1"}, r"axis 'q' is not x, y, z"),
    ({"vibration_sine_lines": "55 0.5 x 0"}, r"has 4 fields"),
    ({"vibration_psd": "20 0.01"}, r"at least two break points"),
    ({"vibration_psd": "20 0.01; 10 0.02"}, r"increasing frequencies"),
    ({"mass": 3.0}, r"unknown mount parameter\(s\) mass"),
])
def test_bad_mount_parameters_are_refused(parameters, message):
    with pytest.raises(ValueError, match=message):
        MountBlock(parameters)


def test_filter_kernel_matches_the_discretisation_and_the_step_cache():
    """x ← A_d x + B_d u per axis (the kernel) against a fresh discretisation of each step,
    on steps that differ by rounding (the cache keeps one per distinct step), with inputs
    given as column views of one array (an FMU's inputs)."""
    block = MountBlock({"rigid": False, "linear_natural_frequency_hz": 30.0, "angular_damping_ratio": 0.4})
    flat = np.zeros((1, 16))
    views = [flat[:, 3 * k:3 * k + 3] for k in range(5)]
    rng = np.random.default_rng(2)
    flat[:, :15] = rng.normal(size=(1, 15))
    block.start(0.0, *views)
    state = {"linear": np.stack([block.outputs["f_b"][0], np.zeros(3), block.outputs["nu_b"][0]], -1),
             "angular": np.stack([block.outputs["omega_ib_b"][0], block.outputs["domega_ib_b"][0],
                                  block.outputs["theta_b"][0]], -1)}
    previous = {"linear": flat[0, 12:15].copy(), "angular": flat[0, 9:12].copy()}
    t = 0.0
    for k in range(1, 60):
        t_next = 0.1 + (k - 1) * 0.005 if k > 1 else 0.005
        flat[:, :15] = rng.normal(size=(1, 15))
        out = block.step(t_next, *views)
        dt = t_next - t
        for channel, (gain, fn, zeta), integral in (
                ("linear", (1.0, 30.0, 0.7), flat[0, 12:15]), ("angular", (1.0, 100.0, 0.4), flat[0, 9:12])):
            ad, bd = discretise(gain, 2 * np.pi * fn, zeta, dt)
            u = (integral - previous[channel]) / dt
            state[channel] = np.einsum("ij,kj->ki", ad, state[channel]) + bd * u[:, None]
            previous[channel] = integral.copy()
        assert np.allclose(out["f_b"][0], state["linear"][:, 0], rtol=1e-13, atol=1e-13)
        assert np.allclose(out["nu_b"][0], state["linear"][:, 2], rtol=1e-13, atol=1e-13)
        assert np.allclose(out["omega_ib_b"][0], state["angular"][:, 0], rtol=1e-13, atol=1e-13)
        assert np.allclose(out["theta_b"][0], state["angular"][:, 2], rtol=1e-13, atol=1e-13)
        t = t_next
    assert 1 < len(block._discrete_cache) <= 64


@pytest.mark.parametrize("parameters", [
    {}, {"linear_gain": 0.9}, {"rigid": False, "linear_natural_frequency_hz": 30.0},
    {"rigid": False, "vibration_sine_lines": "10 1.0 z 0 100"}, {"vibration_sine_lines": "10 1.0 z 0 100"}])
def test_ports_step_the_same_with_flat_inputs_and_with_separate_arrays(parameters):
    """The FMU's inputs (views of one flat array: one kernel argument) and the batch engine's
    (one array per input) give the same outputs bit for bit; repeated and earlier epochs too."""
    from imu_fmu.ports import MountPorts
    from insfmu.fmi.ports import PortArrays

    n = 2
    flat = PortArrays(MountPorts.inputs, n)
    separate = {name: np.zeros_like(view) for name, view in flat.views.items()}
    adapters = [MountPorts({"seed": 3, **parameters}, {"seed", *parameters}, n, 0.0, None) for _ in range(2)]
    rng = np.random.default_rng(5)
    t = 0.0
    for k in range(40):
        flat.flat[float][:, :15] = rng.normal(size=(n, 15))
        t += 0.005 if k % 7 else 0.0
        flat.views["t_in"][:] = t
        step_flat_and_separate(adapters, flat, separate, k == 0, t, 0.005)
        assert adapters[0]._flat is flat.flat[float] and adapters[1]._flat is None
        assert np.array_equal(adapters[0].out.flat[float], adapters[1].out.flat[float])
    flat.views["t_in"][:] = t - 0.001
    for adapter, inputs in zip(adapters, (flat.views, {k: v.copy() for k, v in flat.views.items()})):
        with pytest.raises(ValueError, match=r"Mount: the input epoch t=.* is before the previous one"):
            adapter.step(t, 0.005, inputs)
