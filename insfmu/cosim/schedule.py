"""The multi-rate schedule: which component steps at which tick, and in which order.

Computed once from a :class:`~insfmu.cosim.scenario.Scenario` and walked by every engine that
runs it (the fmpy master, the batch engine): :meth:`Schedule.walk` is their one tick loop,
so that they step the blocks alike.

* Time is an integer count of ticks of the base step h (the greatest common divisor of
  the component steps, or the scenario's ``baseStepSize``): t_n = t_0 + n·h, never an
  accumulated float.
* Component i has period k_i = step_i / h (an integer, or the scenario is refused) and
  steps at the ticks n ≡ 0 (mod k_i) with ``doStep(t_n, k_i·h)``; the last step is cut at
  the stop time. Its inputs are set only then and held in between (sample and hold).
* Gauss-Seidel order is the topological order of the connections (ties in the order the
  scenario lists the components). A cycle is broken deterministically: the first
  component of the cycle in scenario order goes first and reads its cyclic inputs from
  the previous communication point; the connections so delayed are reported. The
  initialisation follows this order.
* A connection from a faster source to a slower destination is **sampled**: at a tick
  where both step, the destination steps first and reads the source's value at the
  tick, before the source moves on (``step_order``). A slow block so samples a fast
  signal at its own epochs k·step, as a sampler does and as Jacobi coupling does; read
  after the source's step it would get the epoch k·step + the source's step. A Gnss
  stepping at 1 s reads the truth of the epoch k, an ImuSensor at 5 ms behind a 1 ms
  Mount the epochs k·5 ms. Every constraint then runs from a slower-or-equal component
  to a faster-or-equal one, so no new cycle can form.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Iterator, Mapping, TypeVar

import numpy as np

from insfmu.cosim.scenario import Connection, Scenario

#: what a tick does to a due component: READ its inputs (set them from its sources' outputs
#: as they are now), or STEP it over [t, t + h]
READ, STEP = 0, 1
Unit = TypeVar("Unit")


class ScheduleError(ValueError):
    """A scenario whose steps or times do not fit on one tick grid."""


@dataclass(frozen=True)
class Schedule:
    base_step: Fraction
    start_time: Fraction
    n_ticks: int
    periods: dict[str, int]  # component → k_i
    order: tuple[str, ...]  # Gauss-Seidel order (the initialisation's)
    delayed: tuple[Connection, ...]  # connections that break a cycle
    record_every: int  # ticks between recorded rows
    connections: tuple[Connection, ...]
    #: connections from a faster source to a slower destination, read before the source steps
    sampled: tuple[Connection, ...]
    #: the order of the steps at a tick: ``order`` with each sampled destination before its source
    step_order: tuple[str, ...]

    def time(self, tick: int) -> float:
        """t_n = t_0 + n·h, rounded once from the exact value."""
        return float(self.start_time + tick * self.base_step)

    def times(self) -> np.ndarray:
        """t_n for n = 0 … n_ticks, each the exact rational value rounded once to a float."""
        h, t0 = self.base_step, self.start_time
        denominator = h.denominator * t0.denominator
        numerators = t0.numerator * h.denominator + np.arange(self.n_ticks + 1, dtype=np.int64) \
            * (h.numerator * t0.denominator)
        if denominator < 2 ** 53 and abs(int(numerators[-1])) < 2 ** 53:
            return numerators / float(denominator)  # exact integers: one correctly rounded division
        return np.array([self.time(n) for n in range(self.n_ticks + 1)])

    def record_ticks(self, lag: int = 0) -> np.ndarray:
        """The ticks at which a row is recorded: every ``record_every``-th, and the last;
        with ``lag`` > 0 also ``lag`` ticks after each, so that a component whose outputs
        hold the epoch ``lag`` ticks back (a Jacobi run, a sensor slower than its truth) has a row at every recorded epoch
        (the analysis compares it with the truth of that row)."""
        ticks = np.arange(0, self.n_ticks + 1, self.record_every)
        ticks = ticks if ticks[-1] == self.n_ticks else np.append(ticks, self.n_ticks)
        if lag > 0:
            ticks = np.union1d(ticks, np.minimum(ticks + lag, self.n_ticks))
        return ticks

    def epoch_lags(self, jacobi: bool) -> dict[str, int]:
        """Component → ticks by which the epoch its outputs hold lags the end of its step,
        under Jacobi coupling (every input read before its source steps) or Gauss-Seidel
        (only the sampled ones): :func:`epoch_lags`."""
        return epoch_lags(self.order, self.connections, self.delayed, self.sampled if not jacobi else
                          self.connections, self.periods)

    def due_cycle(self) -> list[list[str]]:
        """``due(n)`` for n in one cycle of the pattern (the least common multiple of the
        periods, at most the run): ``due(n) == due_cycle()[n % len(due_cycle())]``."""
        cycle = min(math.lcm(*self.periods.values()), self.n_ticks)
        return [self.due(n) for n in range(cycle)]

    def step_ticks(self, name: str, tick: int) -> int:
        """Ticks covered by the step of ``name`` that starts at ``tick`` (cut at the stop)."""
        return min(self.periods[name], self.n_ticks - tick)

    def due(self, tick: int) -> list[str]:
        """Components that step at ``tick``, in the order of their steps."""
        return [name for name in self.step_order if tick % self.periods[name] == 0]

    def step_count(self, name: str) -> int:
        """How many times ``name`` is stepped over the run."""
        return -(-self.n_ticks // self.periods[name])

    def actions(self, jacobi: bool) -> list[list[tuple[int, str]]]:
        """(READ or STEP, component) in the order they happen at tick n, for n in one
        cycle of the pattern (:meth:`due_cycle`): under Gauss-Seidel each due component
        reads just before its own step, so it gets the outputs of those that stepped
        before it at this tick; under Jacobi every due component reads first, then all step."""
        if jacobi:
            return [[(READ, name) for name in due] + [(STEP, name) for name in due] for due in self.due_cycle()]
        return [[(kind, name) for name in due for kind in (READ, STEP)] for due in self.due_cycle()]

    def walk(self, units: Mapping[str, Unit], jacobi: bool, recorded: np.ndarray,
             record: Callable[[int], None] | None = None,
             progress: Callable[[int, int], None] | None = None,
             ahead: Callable[[int, int], int] | None = None) -> Iterator[tuple[int, float, list]]:
        """The tick loop of every engine (the fmpy master, the batch engine): for each tick n,
        ``(n, t_n, actions)`` with actions ``(READ or STEP, units[component], h)`` in the
        order of :meth:`actions`, h = k·h_base the component's step, the last one cut at
        the stop time; the caller does them. Then, once the caller asks for the next tick,
        ``record(n + 1)`` if ``recorded[n + 1]`` (a bool per tick 0 … n_ticks) and
        ``progress(n + 1, n_ticks)`` some 200 times over the run and at its end.

        ``ahead(n, stop)``, if given, is asked first at each tick n from which no step up to
        ``stop`` is cut, ``stop`` at the latest the next tick with a recorded row: it does the
        actions of the ticks n … stop − 1 itself (compiled, :mod:`insfmu.cosim.compiled_ticks`)
        and returns stop; the walk records and reports as after each of them, and goes on
        from stop."""
        n_ticks, h_base = self.n_ticks, float(self.base_step)
        rows = np.flatnonzero(recorded)
        times, recorded = self.times().tolist(), np.asarray(recorded, dtype=bool).tolist()
        named = self.actions(jacobi)
        cycle = [[(kind, units[name], float(self.periods[name] * self.base_step)) for kind, name in actions]
                 for actions in named]
        longest, every = max(self.periods.values()), max(1, n_ticks // 200)
        # the first recorded tick after each tick
        next_row = np.append(rows, n_ticks + 1)[np.searchsorted(rows, np.arange(n_ticks + 1), side="right")].tolist()
        last_ahead = n_ticks - longest   # the last tick from which no step is cut
        tick = 0
        while tick < n_ticks:
            if ahead is not None and tick <= last_ahead:
                reached = ahead(tick, min(next_row[tick], last_ahead + 1))
                if record is not None and recorded[reached]:
                    record(reached)
                if progress is not None and ((reached - 1) // every > (tick - 1) // every or reached == n_ticks):
                    progress(reached, n_ticks)
                tick = reached
                continue
            actions = cycle[tick % len(cycle)]
            if tick + longest > n_ticks:  # near the stop: a step that would pass it is cut there
                actions = [(kind, unit, self.step_ticks(name, tick) * h_base if tick + self.periods[name] > n_ticks
                            else h) for (kind, unit, h), (_, name) in zip(actions, named[tick % len(cycle)])]
            yield tick, times[tick], actions
            if record is not None and recorded[tick + 1]:
                record(tick + 1)
            if progress is not None and (tick % every == 0 or tick + 1 == n_ticks):
                progress(tick + 1, n_ticks)
            tick += 1

    def recorded(self, lag: int = 0) -> np.ndarray:
        """A bool per tick 0 … n_ticks: a row is recorded there (:meth:`record_ticks`)."""
        recorded = np.zeros(self.n_ticks + 1, dtype=bool)
        recorded[self.record_ticks(lag)] = True
        return recorded


def _gcd(values: list[Fraction]) -> Fraction:
    """Greatest common divisor of positive rationals: gcd(p/q, r/s) = gcd(p·s, r·q)/(q·s)."""
    result = values[0]
    for value in values[1:]:
        numerator = math.gcd(result.numerator * value.denominator, value.numerator * result.denominator)
        result = Fraction(numerator, result.denominator * value.denominator)
    return result


def _ticks(what: str, value: Fraction, base: Fraction, hint: str) -> int:
    ratio = value / base
    if ratio.denominator != 1 or ratio <= 0:
        raise ScheduleError(
            f"{what} = {float(value):g} s is not a positive integer multiple of the base step "
            f"{float(base):g} s ({float(ratio):g} steps); {hint}")
    return int(ratio)


def gauss_seidel_order(names: list[str], connections: tuple[Connection, ...]) -> tuple[tuple[str, ...], tuple[Connection, ...]]:
    """Topological order of ``names`` under ``connections``, and the connections delayed
    to break cycles (see the module docstring)."""
    edges = [c for c in connections if c.start_element != c.end_element]
    remaining = list(names)
    order: list[str] = []
    delayed: list[Connection] = []
    while remaining:
        ready = [n for n in remaining if not any(
            c.end_element == n and c.start_element in remaining for c in edges)]
        if ready:
            chosen = ready[0]
        else:  # a cycle: the first remaining component goes first, its inputs delayed
            chosen = remaining[0]
            delayed += [c for c in edges if c.end_element == chosen and c.start_element in remaining]
        order.append(chosen)
        remaining.remove(chosen)
    return tuple(order), tuple(delayed)


def base_step(scenario: Scenario) -> Fraction:
    """The scenario's base step: its own, else the greatest common divisor of the steps."""
    given = [c.step for c in scenario.components if c.step is not None]
    if scenario.base_step is not None:
        if scenario.base_step <= 0:
            raise ScheduleError(f"baseStepSize = {float(scenario.base_step):g} s must be positive")
        return scenario.base_step
    if not given:
        raise ScheduleError(
            "no step size: give the DefaultExperiment a baseStepSize (osp:FixedStepAlgorithm) "
            "or the components an osp:StepSizeHint")
    return _gcd(given)


def make_schedule(scenario: Scenario) -> Schedule:
    """The schedule of ``scenario``; :class:`ScheduleError` names the step that does not fit."""
    steps = {c.name: c.step for c in scenario.components}
    base = base_step(scenario)
    periods = {}
    for name, step in steps.items():
        periods[name] = 1 if step is None else _ticks(
            f"component {name!r}: step size", step, base,
            "its rate must be an integer fraction of the base rate")
    if scenario.stop_time is None:
        raise ScheduleError("no stop time: set DefaultExperiment stopTime or give --stop-time")
    duration = scenario.stop_time - scenario.start_time
    if duration <= 0:
        raise ScheduleError(
            f"stop time {float(scenario.stop_time):g} s is not after the start time "
            f"{float(scenario.start_time):g} s")
    n_ticks = _ticks("the run length (stop time - start time)", duration, base,
                     "choose a stop time on the tick grid")
    interval = scenario.output_interval if scenario.output_interval is not None else base
    record_every = _ticks("the output interval", interval, base,
                          "choose an output interval that is a multiple of the base step")
    names = [c.name for c in scenario.components]
    order, delayed = gauss_seidel_order(names, scenario.connections)
    sampled = tuple(c for c in scenario.connections if periods[c.end_element] > periods[c.start_element])
    step_order, _ = gauss_seidel_order(names, tuple(_reversed(c) if c in sampled else c
                                                    for c in scenario.connections))
    return Schedule(base, scenario.start_time, n_ticks, periods, order, delayed, record_every,
                    scenario.connections, sampled, step_order)


def _reversed(c: Connection) -> Connection:
    """``c`` as an ordering constraint the other way round: its destination steps first."""
    return Connection(c.end_element, c.end_connector, c.start_element, c.start_connector)


def epoch_lags(order: tuple[str, ...], connections: tuple[Connection, ...], delayed: tuple[Connection, ...],
               read_before: tuple[Connection, ...], periods: dict[str, int]) -> dict[str, int]:
    """Ticks by which the epoch each component's outputs hold lags the end of its step.

    A component of period P reads an input at the start of its step [t, t + P]. Read
    before the source steps at t (``read_before``: every connection under Jacobi
    coupling, the sampled ones under Gauss-Seidel) it gets the source's epoch
    t − lag(source), so lag = P + lag(source); read after the source's step
    [t, t + P_s] it gets t + P_s − lag(source), so lag = P − P_s + lag(source). Under
    Gauss-Seidel a chain at one rate has no lag; under Jacobi each block adds a step.

    The epoch follows the inputs from sources as fast as the destination or faster (the
    stream it integrates); a slower source hands over events that carry their own epochs
    (a GNSS fix into the navigation), followed only when there is nothing else; the
    longest path counts. ``order`` is topological; a connection that breaks a cycle is
    not followed."""
    lags: dict[str, int] = {}
    for name in order:
        inputs = [c for c in connections
                  if c.end_element == name and c not in delayed and c.start_element in lags]
        stream = [c for c in inputs if periods[c.start_element] <= periods[name]] or inputs
        lags[name] = max((lags[c.start_element] + periods[name]
                          - (0 if c in read_before else periods[c.start_element]) for c in stream), default=0)
    return lags
