"""insfmu.numerics.pairwise: numpy's pairwise summation reproduced to the bit by a kernel."""
import numpy as np
from numba import njit

from insfmu.numerics.pairwise import pairwise_sum


@njit
def _row_sums(a, start, count):
    out = np.empty(a.shape[0])
    for n in range(a.shape[0]):
        out[n] = pairwise_sum(a, n, start, count)
    return out


def test_pairwise_sum_is_numpys_sum_to_the_bit():
    """Every regime of numpy's order (in turn below 8, 8 partial sums to 128, halves above)
    on terms spread over 12 decades, from an offset start."""
    rng = np.random.default_rng(2)
    for count in [*range(1, 140), 255, 256, 257, 300, 1000, 4099]:
        a = rng.normal(size=(8, count + 2)) * 10.0 ** rng.uniform(-6, 6, size=(8, count + 2))
        assert np.array_equal(_row_sums(a, 2, count), a[:, 2:].sum(axis=-1)), count
