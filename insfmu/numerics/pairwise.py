"""numpy's pairwise summation, to the bit, in compiled kernels: :func:`pairwise_sum`.

numpy's ``sum`` over a contiguous axis adds fewer than 8 elements in turn, up to 128 in 8
partial sums combined pairwise, and more as the sum of two halves split at a multiple of
8 (``pairwise_sum`` in numpy's ``loops_utils.h``). A kernel that must give the numbers
numpy gave (a bias-instability state sum, the attitude-rate window) adds in that order.

Public: :func:`pairwise_sum`.
"""
from __future__ import annotations

import numpy as np

from insfmu.numerics.jit import kernel


@kernel
def _block_sum(a, n, start, count):
    """a[n, start] + … + a[n, start + count − 1], count ≤ 128, in numpy's order (below 8 in
    turn, else 8 partial sums combined pairwise, then the remainder)."""
    if count < 8:
        total = 0.0
        for i in range(start, start + count):
            total += a[n, i]
        return total
    r0, r1, r2, r3 = a[n, start], a[n, start + 1], a[n, start + 2], a[n, start + 3]
    r4, r5, r6, r7 = a[n, start + 4], a[n, start + 5], a[n, start + 6], a[n, start + 7]
    i = 8
    while i < count - count % 8:
        j = start + i
        r0 += a[n, j]
        r1 += a[n, j + 1]
        r2 += a[n, j + 2]
        r3 += a[n, j + 3]
        r4 += a[n, j + 4]
        r5 += a[n, j + 5]
        r6 += a[n, j + 6]
        r7 += a[n, j + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        total += a[n, start + i]
        i += 1
    return total


@kernel(allocates=True)
def _long_sum(a, n, start, count):
    """:func:`pairwise_sum` above 128 elements: numpy's pairwise recursion (halves split at a
    multiple of 8) unrolled into a stack (numba's cache cannot load a recursive function)."""
    starts, sizes = np.empty(64, np.int64), np.empty(64, np.int64)
    stages, partial = np.zeros(64, np.int64), np.empty(64)
    depth = 0
    starts[0], sizes[0] = start, count
    value = 0.0
    while True:
        first, size, stage = starts[depth], sizes[depth], stages[depth]
        half = size // 2
        half -= half % 8
        if size <= 128:
            value = _block_sum(a, n, first, size)
            depth -= 1
        elif stage == 0:
            stages[depth] = 1
            depth += 1
            starts[depth], sizes[depth], stages[depth] = first, half, 0
            continue
        elif stage == 1:
            partial[depth] = value
            stages[depth] = 2
            depth += 1
            starts[depth], sizes[depth], stages[depth] = first + half, size - half, 0
            continue
        else:
            value = partial[depth] + value
            depth -= 1
        if depth < 0:
            return value


@kernel
def pairwise_sum(a, n, start, count):
    """Σ_j a[n, start + j], j < count, as numpy's ``sum`` adds them, to the bit."""
    if count <= 128:
        return _block_sum(a, n, start, count)
    return _long_sum(a, n, start, count)
