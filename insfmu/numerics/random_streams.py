"""Independent, seeded random streams of a block, one per source of randomness.

Every random draw of a run comes from the generator the scenario seeds (DESIGN §3;
:mod:`insfmu.fmi.seeding` gives each component its ``seed``). A block splits its seed into
one child stream per *source* (:class:`numpy.random.SeedSequence.spawn`): the calibration
draw, the in-run bias amplitudes, the temperature sensor, each noise term, the failure
noise, the vibration phases. Turning one noise term on or off therefore leaves the draws
of every other source unchanged (a sensitivity study changes one thing at a time).

Runs: a block steps N runs at once (leading run axis). ``seed`` is either

* one integer: one generator per source draws the arrays ``(N, ...)`` of all runs; or
* a sequence of N integers: one generator per run and per source, so that run ``i`` of
  the batch draws exactly what a one-run block seeded with ``seed[i]`` draws (an FMU
  instance is such a one-run block).

For N = 1 both forms give the same numbers.

A compiled kernel reads a stream's draws in place (:meth:`RandomStreams.ahead`, then
:meth:`RandomStreams.advance`): the same values, without a Python call per draw.

Public: :class:`RandomStreams`.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

#: draws per run fetched at once from a per-run generator (memory: N × BUFFER × 8 bytes per stream)
BUFFER = 1024


class RandomStreams:
    """Named random streams for ``n_runs`` runs.

    Parameters
    ----------
    seed : int or sequence of int
        See the module docstring.
    n_runs : int
    names : sequence of str
        The sources, in a fixed order (the order decides which child stream each gets:
        append new names at the end to keep the existing draws).
    """

    def __init__(self, seed: int | Sequence[int], n_runs: int, names: Sequence[str]):
        self.n_runs = n_runs
        self.names = tuple(names)
        seeds = np.atleast_1d(np.asarray(seed))
        if seeds.ndim != 1 or not np.issubdtype(seeds.dtype, np.integer):
            raise ValueError(f"seed {seed!r}: give one integer or one integer per run")
        if np.any(seeds < 0):
            raise ValueError(f"seed {seed!r}: seeds must be non-negative integers")
        if np.ndim(seed) == 0:
            children = np.random.SeedSequence(int(seeds[0])).spawn(len(self.names))
            self._batch = {n: np.random.default_rng(c) for n, c in zip(self.names, children)}
            self._per_run = None
        else:
            if len(seeds) != n_runs:
                raise ValueError(f"{len(seeds)} seeds given for {n_runs} runs; give one per run")
            per_run = [np.random.SeedSequence(int(s)).spawn(len(self.names)) for s in seeds]
            self._per_run = {n: [np.random.default_rng(children[k]) for children in per_run]
                             for k, n in enumerate(self.names)}
            self._batch = None
        self._buffers: dict[str, tuple[str, int, np.ndarray]] = {}  # name → (method, used, draws)
        self._ahead: dict[str, tuple[str, int, int, np.ndarray]] = {}  # one seed: name → (method, size, used, draws)

    def _draw(self, name: str, method: str, shape: tuple[int, ...]) -> np.ndarray:
        if self._batch is not None:
            return getattr(self._batch[name], method)((self.n_runs,) + tuple(shape))
        return self._buffered(name, method, int(np.prod(shape, dtype=int))).reshape((self.n_runs,) + tuple(shape))

    def _buffered(self, name: str, method: str, count: int) -> np.ndarray:
        """The next ``count`` draws of every run's stream ``name``, (N, count).

        A generator's values do not depend on how many are drawn per call (numpy draws
        an array element by element), so drawing :data:`BUFFER` at a time gives each run
        the numbers it draws alone, without one generator call per run and sample. A
        stream must keep to one method (uniform/unit or normal): a buffer filled by one
        method cannot serve the other."""
        buffer, used = self._per_run_buffer(name, method, count)
        self._buffers[name] = (method, used + count, buffer)
        return buffer[:, used:used + count]

    def _per_run_buffer(self, name: str, method: str, count: int) -> tuple[np.ndarray, int]:
        """Stream ``name``'s per-run buffer holding at least ``count`` unused draws, and
        the index of the first unused one."""
        held, used, buffer = self._buffers.get(name, (method, 0, np.empty((self.n_runs, 0))))
        if held != method and used < buffer.shape[1]:
            raise RuntimeError(f"random stream {name!r} is drawn with both {held} and {method}; "
                               f"give each method its own stream")
        if used + count > buffer.shape[1]:
            fresh = np.stack([getattr(g, method)(max(BUFFER, count)) for g in self._per_run[name]])
            buffer, used = np.concatenate([buffer[:, used:], fresh], axis=1), 0
            self._buffers[name] = (method, used, buffer)
        return buffer, used

    def uniform(self, name: str, shape: tuple[int, ...] = ()) -> np.ndarray:
        """Uniform draws in [−1, 1), shape ``(N, *shape)``."""
        return 2.0 * self._draw(name, "random", shape) - 1.0

    def unit(self, name: str, shape: tuple[int, ...] = ()) -> np.ndarray:
        """Uniform draws in [0, 1), shape ``(N, *shape)``."""
        return self._draw(name, "random", shape)

    def normal(self, name: str, shape: tuple[int, ...] = ()) -> np.ndarray:
        """Standard normal draws, shape ``(N, *shape)``."""
        return self._draw(name, "standard_normal", shape)

    # --- compiled kernels: the draws read in place ----------------------------------
    def ahead(self, name: str, method: str, per_step: int, count: int) -> tuple[np.ndarray, int]:
        """Draws of stream ``name`` for a compiled kernel to read in place, without a call
        per draw: ``(draws, start)``, ``draws`` a C-ordered (N, M) float array in which run
        n's next draws are ``draws[n, start]``, ``draws[n, start + 1]``, …, at least
        ``count`` of them. Nothing is consumed: say how many the kernel read with
        :meth:`advance` (then call :meth:`ahead` again for more).

        ``method`` is ``"random"`` (the draws of :meth:`unit`; :meth:`uniform` is 2u − 1) or
        ``"standard_normal"`` (:meth:`normal`); ``per_step`` is the size of one draw of the
        stream (``prod(shape)`` of the other methods: 3 for a (3,) draw), and the kernel
        reads whole draws of that size, a run's elements in order. The values are those the
        other methods give in the same order, for both forms of seed:

        * one seed: a draw of ``per_step`` elements is ``(N, per_step)`` from the generator,
          so K draws are fetched at once as (K, N, per_step) and laid out per run;
        * one seed per run: ``draws`` is the per-run buffer the other methods read
          (:data:`BUFFER` draws per run at a time), shared with them.

        With one seed the generator has then given the draws fetched ahead: the stream is
        to be read through :meth:`ahead` only from then on."""
        if self._batch is not None:
            held, size, used, buffer = self._ahead.get(name, (method, per_step, 0, np.empty((self.n_runs, 0))))
            if held != method or size != per_step:
                raise RuntimeError(f"random stream {name!r} is read ahead with {held} draws of {size}; "
                                   f"it cannot serve {method} draws of {per_step}")
            if used + count > buffer.shape[1]:
                steps = max(BUFFER // per_step, -(-(count - (buffer.shape[1] - used)) // per_step), 1)
                fresh = getattr(self._batch[name], method)((steps, self.n_runs, per_step))
                fresh = fresh.transpose(1, 0, 2).reshape(self.n_runs, steps * per_step)
                buffer, used = np.ascontiguousarray(np.concatenate([buffer[:, used:], fresh], axis=1)), 0
            self._ahead[name] = (method, per_step, used, buffer)
            return buffer, used
        buffer, used = self._per_run_buffer(name, method, count)
        self._buffers[name] = (method, used, buffer)
        return buffer, used

    def advance(self, name: str, count: int) -> None:
        """Consume ``count`` draws per run of stream ``name`` (read in place after :meth:`ahead`)."""
        if self._batch is not None:
            method, per_step, used, buffer = self._ahead[name]
            if count % per_step:
                raise ValueError(f"random stream {name!r}: {count} draws is not a whole number of draws of {per_step}")
            self._ahead[name] = (method, per_step, used + count, buffer)
        else:
            method, used, buffer = self._buffers[name]
            self._buffers[name] = (method, used + count, buffer)
