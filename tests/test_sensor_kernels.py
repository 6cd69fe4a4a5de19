"""RandomStreams' kernel API (ahead/advance) against the existing methods' draws, and the
ImuSensor kernel's numpy-order sum."""
import numpy as np
import pytest

from insfmu.numerics.random_streams import BUFFER, RandomStreams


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
