"""RandomStreams' kernel API (ahead/advance) against the existing methods' draws, and the
ImuSensor kernel's numpy-order sum."""
import numpy as np
import pytest

from insfmu.random_streams import BUFFER, RandomStreams


@pytest.mark.parametrize("seed", [7, [3, 4, 5]])
@pytest.mark.parametrize("method,per_step", [("random", 3), ("standard_normal", 21), ("random", 1)])
def test_ahead_reads_the_draws_the_methods_give(seed, method, per_step):
    n_runs, steps = 3, 2 * BUFFER // per_step + 5
    names = ("a", "b")
    reference, streams = RandomStreams(seed, n_runs, names), RandomStreams(seed, n_runs, names)
    draw = {"random": "unit", "standard_normal": "normal"}[method]
    # a draw through the methods first, then the kernel API from where it left off
    assert np.array_equal(getattr(reference, draw)("b", (per_step,)), getattr(streams, draw)("b", (per_step,)))
    got = []
    draws, start = streams.ahead("b", method, per_step, per_step)
    for _ in range(steps):
        if start + per_step > draws.shape[1]:
            streams.advance("b", 0)
            draws, start = streams.ahead("b", method, per_step, per_step)
        got.append(draws[:, start:start + per_step].copy())
        streams.advance("b", per_step)
        start += per_step
        draws, start = streams.ahead("b", method, per_step, per_step)
    expected = [getattr(reference, draw)("b", (per_step,)) for _ in range(steps)]
    assert np.array_equal(np.array(got), np.array(expected))
    assert np.array_equal(reference.uniform("a", (2,)), streams.uniform("a", (2,)))  # other streams untouched


def test_ahead_with_one_seed_keeps_to_one_draw_size():
    streams = RandomStreams(1, 2, ("a",))
    streams.ahead("a", "random", 3, 3)
    with pytest.raises(RuntimeError, match="read ahead"):
        streams.ahead("a", "random", 2, 2)


def test_state_sum_is_numpys_sum_to_the_bit():
    from numba import njit
    from imu_fmu.noise import state_sum

    @njit
    def sums(a, count):
        out = np.empty(a.shape[0])
        for n in range(a.shape[0]):
            out[n] = state_sum(a, n, 1, count)
        return out

    rng = np.random.default_rng(2)
    for count in (1, 5, 7, 8, 9, 16, 23, 128, 129, 300, 1000):
        a = rng.normal(size=(20, count + 1)) * 10.0 ** rng.uniform(-6, 6, size=(20, count + 1))
        assert np.array_equal(sums(a, count), a[:, 1:].sum(axis=-1)), count
