"""The Gnss block: fix epochs and exact time tags, latency, outages, error statistics,
seeding, configuration errors."""
import math

import numpy as np
import pytest

from gnss_fmu.gnss import GnssBlock, parse_outages

PERFECT = {"position_white_sigma": 0.0, "position_markov_sigma": 0.0,
           "velocity_white_sigma": 0.0, "velocity_markov_sigma": 0.0, "outages": ""}


def truth(t):
    """A made-up truth: r = (t, 2t, 3t) km-ish, v = its derivative, shape (1, 3)."""
    return np.array([[1e3 * t, 2e3 * t, 3e3 * t]]), np.array([[1e3, 2e3, 3e3]])


def drive(block, h, t_end, lag=False):
    """Step the block at h from 0 to t_end; ``lag``: the truth of each step is at its start
    (a Jacobi master) instead of its end. Returns the releases (time, fix_t, count, valid, r)."""
    releases = []
    count = block.outputs["fix_count"][0]
    for k in range(int(round(t_end / h))):
        t = k * h
        t_truth = t if lag else (k + 1) * h
        out = block.step(*truth(t_truth), t_truth, t, h)
        if out["fix_count"][0] != count:
            count = out["fix_count"][0]
            releases.append(((k + 1) * h, out["fix_t"][0], count, bool(out["fix_valid"][0]), out["fix_r_i"][0].copy()))
    return releases


def test_fixes_are_tagged_with_their_epoch_and_released_after_the_latency():
    block = GnssBlock({**PERFECT, "latency": 0.1}, 1, 0.0)
    block.outputs_at_start(*truth(0.0), 0.0)
    releases = drive(block, 0.005, 10.0)
    assert [k for _, _, k, _, _ in releases] == list(range(1, 11))      # epochs 0 … 9 (10 at 10.1 s)
    for k, (time, tag, _, valid, r) in enumerate(releases):
        assert tag == pytest.approx(k, abs=1e-12)
        assert time == pytest.approx(k + 0.1, abs=1e-9)
        assert valid
        assert np.array_equal(r, truth(tag)[0][0])                     # perfect: the truth at the tag


def test_the_tag_is_the_truth_epoch_whatever_the_master_order():
    """Jacobi: each step reads the truth at its start; the fix of epoch k is then measured
    one step later, still tagged k, and the same positions come out."""
    gauss_seidel = GnssBlock({**PERFECT, "latency": 0.0}, 1, 0.0)
    jacobi = GnssBlock({**PERFECT, "latency": 0.0}, 1, 0.0)
    for block in (gauss_seidel, jacobi):
        block.outputs_at_start(*truth(0.0), 0.0)
    a = drive(gauss_seidel, 0.01, 5.0)
    b = drive(jacobi, 0.01, 5.0, lag=True)          # epoch 5 would be read by the step after 5 s
    assert len(b) == 4 and len(a) == 5
    a = a[:4]
    assert [x[1] for x in a] == pytest.approx([x[1] for x in b], abs=1e-12)
    assert [x[0] for x in b] == pytest.approx([x[0] + 0.01 for x in a], abs=1e-9)   # one step later
    for x, y in zip(a, b):
        assert np.array_equal(x[4], y[4])


def test_a_step_that_does_not_divide_the_interval_tags_the_first_truth_epoch_past_it():
    block = GnssBlock({**PERFECT, "latency": 0.0}, 1, 0.0)
    releases = drive(block, 0.3, 4.0)       # no initial measurement: epoch 0 is first seen at 0.3 s
    assert [round(tag, 9) for _, tag, _, _, _ in releases] == [0.3, 1.2, 2.1, 3.0]
    for _, tag, _, _, r in releases:
        assert np.array_equal(r, truth(tag)[0][0])


def test_outage_windows_give_invalid_fixes():
    block = GnssBlock({**PERFECT, "outages": "0 35; 40 42.5", "latency": 0.0}, 1, 0.0)
    block_initial_valid = bool(block.outputs_at_start(*truth(0.0), 0.0)["fix_valid"][0])
    releases = drive(block, 0.05, 50.0)
    valid = {round(tag): ok for _, tag, _, ok, _ in releases}
    assert not any(valid[k] for k in range(1, 35))            # (epoch 0: on the initial outputs)
    assert not block_initial_valid
    assert valid[35] and valid[39] and valid[43]
    assert not valid[40] and not valid[41] and not valid[42]
    assert parse_outages("") == [] and parse_outages(" 0 35 ;") == [(0.0, 35.0)]


def test_the_default_has_no_fix_in_the_first_35_s():
    block = GnssBlock({}, 1, 0.0)
    block.outputs_at_start(*truth(0.0), 0.0)
    releases = drive(block, 0.1, 37.0)
    assert [round(tag) for _, tag, _, ok, _ in releases if ok] == [35, 36]


def test_error_statistics_white_plus_gauss_markov():
    """Across runs: var e_k = σ_w² + σ_m², cov(e_k, e_k+1) = σ_m² exp(−Δt/τ) (first-order
    Gauss-Markov, Gelb 1974 §3.8)."""
    sigma_w, sigma_m, tau, n = 1.5, 3.0, 4.0, 4000
    block = GnssBlock({**PERFECT, "position_white_sigma": sigma_w, "position_markov_sigma": sigma_m,
                       "position_markov_tau": tau, "latency": 0.0, "seed": 11}, n, 0.0)
    errors = []
    for k in range(1, 9):
        r, v = truth(float(k))
        out = block.step(np.repeat(r, n, 0), np.repeat(v, n, 0), float(k), k - 1.0, 1.0)
        errors.append(out["fix_r_i"] - r)
    e = np.stack(errors)                                   # (epochs, runs, axes)
    variance = e.var(axis=1).mean()
    covariance = np.mean([np.mean(e[k] * e[k + 1]) for k in range(len(e) - 1)])
    assert variance == pytest.approx(sigma_w**2 + sigma_m**2, rel=0.05)
    assert covariance == pytest.approx(sigma_m**2 * math.exp(-1.0 / tau), rel=0.08)


def test_draws_are_seeded_and_one_term_does_not_change_the_others():
    def position_errors(**parameters):
        block = GnssBlock({**PERFECT, "position_white_sigma": 1.0, "position_markov_sigma": 1.0,
                           "latency": 0.0, "seed": 5, **parameters}, 1, 0.0)
        block.outputs_at_start(*truth(0.0), 0.0)
        return {round(tag, 6): r - truth(tag)[0][0] for _, tag, _, ok, r in drive(block, 0.5, 6.0) if ok}

    first = position_errors()
    assert len(first) == 6
    again = position_errors()
    other_terms = position_errors(velocity_white_sigma=3.0, outages="2 3")   # outage: epoch 2 invalid
    assert sorted(other_terms) == [1, 3, 4, 5, 6]
    for tag, error in first.items():
        assert np.array_equal(error, again[tag])
        if tag in other_terms:
            assert np.array_equal(error, other_terms[tag])
    assert not np.array_equal(first[1], position_errors(seed=6)[1])


@pytest.mark.parametrize("parameters, message", [
    ({"latency": 1.0}, r"latency=1.0 s: valid latencies are 0 <= latency < fix_interval=1.0 s"),
    ({"latency": 2.5, "fix_interval": 2.0}, r"latency=2.5 s"),
    ({"latency": -0.1}, r"latency=-0.1 s"),
    ({"fix_interval": 0.0}, r"fix_interval=0.0 s: give a positive interval"),
    ({"position_white_sigma": -1.0}, r"position_white_sigma=-1.0 m: a standard deviation must be >= 0"),
    ({"velocity_markov_sigma": -0.1}, r"velocity_markov_sigma=-0.1 m/s"),
    ({"position_markov_tau": 0.0}, r"position_markov_tau=0.0 s: a correlation time must be > 0"),
    ({"outages": "10"}, r"outages='10': window '10' is not two numbers"),
    ({"outages": "10 5"}, r"window '10 5' ends before it starts"),
    ({"seed": -3}, r"seed=-3"),
    ({"rate": 1.0}, r"unknown gnss parameter\(s\) rate"),
])
def test_bad_configuration_is_a_clear_error(parameters, message):
    with pytest.raises(ValueError, match=message):
        GnssBlock(parameters, 1, 0.0)


def test_a_zero_latency_fix_at_the_start_is_on_the_initial_outputs():
    block = GnssBlock({**PERFECT, "latency": 0.0}, 1, 0.0)
    out = block.outputs_at_start(*truth(0.0), 0.0)
    assert out["fix_count"][0] == 1 and out["fix_valid"][0] and out["fix_t"][0] == 0.0


def test_the_source_preset_gives_exact_fixes_and_parameters_beside_it_override_it():
    """preset=source: the truth itself at every fix (the source's study had no GNSS error);
    a parameter set beside the preset wins; an unknown preset is refused by name."""
    from gnss_fmu.ports import GnssPorts
    from insfmu.fmi.ports import PortArrays

    defaults = {name: value for name, (value, _, _) in GnssPorts.parameters().items()}

    def last_fix(values, assigned):
        ports = GnssPorts({**defaults, **values}, assigned, 1, 0.0, 100.0)
        inputs = PortArrays(GnssPorts.inputs, 1)
        for k in range(400):
            t = 0.1 * k
            inputs.views["r_i"][...], inputs.views["v_i"][...], inputs.views["t"][...] = [7e6 + t, 0, 0], [1, 0, 0], t
            out = ports.start(inputs.views) if k == 0 else ports.step(t - 0.1, 0.1, inputs.views)
        return out["fix_t"][0], out["fix_r_i"][0].copy(), out["fix_count"][0]

    t, r, count = last_fix({"preset": "source"}, {"preset"})
    assert (t, count) == (39.0, 40) and np.array_equal(r, [7e6 + 39.0, 0, 0])
    t, r, _ = last_fix({"preset": "source", "position_white_sigma": 3.0}, {"preset", "position_white_sigma"})
    assert 0 < np.max(np.abs(r - [7e6 + 39.0, 0, 0])) < 30
    _, noisy, _ = last_fix({}, set())
    assert np.max(np.abs(noisy - [7e6 + 39.0, 0, 0])) > 0.1       # the insfmu preset: a receiver's errors
    with pytest.raises(ValueError, match="gnss parameter preset='perfect': valid presets are 'insfmu', 'source'"):
        GnssPorts({**defaults, "preset": "perfect"}, {"preset"}, 1, 0.0, 100.0)
