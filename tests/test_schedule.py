"""The multi-rate schedule: tick grid, periods, Gauss-Seidel order, cycles, refusals."""
from fractions import Fraction

import pytest

from insfmu.schedule import ScheduleError, gauss_seidel_order, make_schedule

from conftest import component, scenario


def _scenario(tmp_path, steps, links=(), stop="1", **kwargs):
    return scenario([component(tmp_path, name, "Gain", step) for name, step in steps.items()], links, stop, **kwargs)


def test_base_step_is_the_gcd_of_the_steps(tmp_path):
    schedule = make_schedule(_scenario(tmp_path, {"ins": "0.005", "gnss": "1", "temp": "2"}, stop="10"))
    assert schedule.base_step == Fraction(1, 200)
    assert schedule.periods == {"ins": 1, "gnss": 200, "temp": 400}
    assert schedule.n_ticks == 2000
    assert schedule.step_count("gnss") == 10 and schedule.step_count("temp") == 5


def test_recorded_ticks_are_every_output_interval_and_the_stop(tmp_path):
    cut = make_schedule(_scenario(tmp_path, {"a": "0.1"}, stop="1", output_interval=Fraction(4, 10)))
    assert cut.record_ticks().tolist() == [0, 4, 8, 10]           # the stop is recorded off the interval
    even = make_schedule(_scenario(tmp_path, {"a": "0.1"}, stop="0.8", output_interval=Fraction(4, 10)))
    assert even.record_ticks().tolist() == [0, 4, 8]


def test_time_is_not_accumulated(tmp_path):
    schedule = make_schedule(_scenario(tmp_path, {"a": "0.1"}, stop="1000"))
    assert schedule.time(10000) == 1000.0  # summing 0.1 ten thousand times gives 1000.0000000001588
    assert sum([0.1] * 10000) != 1000.0


def test_step_not_on_the_base_grid_is_refused(tmp_path):
    with pytest.raises(ScheduleError, match=r"component 'b': step size = 0.015 s is not a positive integer "
                                            r"multiple of the base step 0.01 s"):
        make_schedule(_scenario(tmp_path, {"a": "0.01", "b": "0.015"}, base_step=Fraction("0.01")))


def test_stop_time_off_the_grid_is_refused(tmp_path):
    with pytest.raises(ScheduleError, match="run length .* 0.0125 s is not a positive integer multiple"):
        make_schedule(_scenario(tmp_path, {"a": "0.01"}, stop="0.0125"))


def test_no_step_at_all_is_refused(tmp_path):
    with pytest.raises(ScheduleError, match="no step size"):
        make_schedule(_scenario(tmp_path, {"a": None}))


def test_last_step_is_cut_at_the_stop_time(tmp_path):
    schedule = make_schedule(_scenario(tmp_path, {"fast": "0.5", "slow": "3"}, stop="4"))
    assert schedule.due(6) == ["fast", "slow"] and schedule.step_ticks("slow", 6) == 2


def test_gauss_seidel_order_follows_the_connections(tmp_path):
    s = _scenario(tmp_path, {"c": "1", "b": "1", "a": "1"}, ["a.y -> b.u", "b.y -> c.u"])
    assert gauss_seidel_order([c.name for c in s.components], s.connections) == (("a", "b", "c"), ())


def test_cycle_is_broken_deterministically_and_reported(tmp_path):
    s = _scenario(tmp_path, {"b": "1", "a": "1", "src": "1"}, ["src.y -> a.u", "a.y -> b.u", "b.y -> a.u"])
    order, delayed = gauss_seidel_order([c.name for c in s.components], s.connections)
    assert order == ("src", "b", "a")
    assert [str(c) for c in delayed] == ["a.y -> b.u"]


def test_tick_times_are_the_exact_values_rounded_once(tmp_path):
    schedule = make_schedule(_scenario(tmp_path, {"a": "0.1"}, stop="1000.3", start_time=Fraction("0.3")))
    expected = [float(Fraction("0.3") + n * Fraction("0.1")) for n in range(schedule.n_ticks + 1)]
    assert schedule.times().tolist() == expected


def test_due_cycle_repeats_the_due_pattern(tmp_path):
    schedule = make_schedule(_scenario(tmp_path, {"ins": "0.005", "gnss": "1", "temp": "2", "odd": "0.015"},
                                       stop="20"))
    cycle = schedule.due_cycle()
    assert len(cycle) == 1200  # lcm(1, 200, 400, 3)
    assert all(schedule.due(n) == cycle[n % len(cycle)] for n in range(schedule.n_ticks))


def test_jacobi_lags_add_one_step_of_each_source_along_the_longest_path(tmp_path):
    """a (0.1 s) → b (0.2 s) → c, and a → c: c's inputs from b are a step of a plus a step
    of b late (3 ticks), from a 1; the longest counts. A Jacobi run records a row that
    many ticks after each recorded tick too."""
    s = _scenario(tmp_path, {"a": "0.1", "b": "0.2", "c": "0.1"}, ["a.y -> b.u", "b.y -> c.u", "a.y -> c.u"],
                  stop="1", output_interval=Fraction(1, 2))
    schedule = make_schedule(s)
    assert schedule.jacobi_lags == {"a": 0, "b": 1, "c": 3}
    assert schedule.record_ticks(3).tolist() == [0, 3, 5, 8, 10]   # the last row is the stop's
