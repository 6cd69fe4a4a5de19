"""The multi-rate schedule: tick grid, periods, Gauss-Seidel order, cycles, refusals."""
from fractions import Fraction

import pytest
from conftest import component, scenario

from insfmu.cosim.schedule import READ, STEP, ScheduleError, gauss_seidel_order, make_schedule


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
    """a → b → c → d, a → d (all 0.1 s): d's inputs from c are a step of a, b and c late
    (3 ticks), from a 1; the longest counts. A Jacobi run records a row that many ticks
    after each recorded tick too."""
    s = _scenario(tmp_path, {"a": "0.1", "b": "0.1", "c": "0.1", "d": "0.1"},
                  ["a.y -> b.u", "b.y -> c.u", "c.y -> d.u", "a.y -> d.u"], stop="1", output_interval=Fraction(1, 2))
    schedule = make_schedule(s)
    assert schedule.epoch_lags(jacobi=True) == {"a": 0, "b": 1, "c": 2, "d": 3}
    assert schedule.epoch_lags(jacobi=False) == {"a": 0, "b": 0, "c": 0, "d": 0}
    assert schedule.record_ticks(3).tolist() == [0, 3, 5, 8, 10]   # the last row is the stop's


def test_epoch_lags_follow_the_stream_not_a_slower_source(tmp_path):
    """a (0.1 s) → b (0.2 s) → c (0.1 s), a → c: b samples a at its step start under both
    couplings, so at its step end it holds a's epoch of 2 ticks before; c's epoch follows
    a, its stream (1 tick under Jacobi, none under Gauss-Seidel), not the slower b's events."""
    s = _scenario(tmp_path, {"a": "0.1", "b": "0.2", "c": "0.1"}, ["a.y -> b.u", "b.y -> c.u", "a.y -> c.u"],
                  stop="1")
    assert make_schedule(s).epoch_lags(jacobi=True) == {"a": 0, "b": 2, "c": 1}
    assert make_schedule(s).epoch_lags(jacobi=False) == {"a": 0, "b": 2, "c": 0}


def test_a_sensor_slower_than_its_truth_lags_one_sensor_step(tmp_path):
    """truth, mount (1 ms) → imu, correction, nav (5 ms): the imu samples the mount at its
    step start, so every block behind it holds the epoch of 5 ticks before under
    Gauss-Seidel; under Jacobi each block adds its step: 1, 6, 11, 16 ticks."""
    s = _scenario(tmp_path, {"truth": "0.001", "mount": "0.001", "imu": "0.005", "sc": "0.005", "nav": "0.005"},
                  ["truth.y -> mount.u", "mount.y -> imu.u", "imu.y -> sc.u", "sc.y -> nav.u"], stop="1")
    schedule = make_schedule(s)
    assert schedule.epoch_lags(jacobi=False) == {"truth": 0, "mount": 0, "imu": 5, "sc": 5, "nav": 5}
    assert schedule.epoch_lags(jacobi=True) == {"truth": 0, "mount": 1, "imu": 6, "sc": 11, "nav": 16}


def test_a_slower_destination_samples_its_faster_source_at_its_step_start(tmp_path):
    """truth (5 ms) → gnss (0.1 s) → nav (5 ms), truth → nav: the initialisation follows the
    connections; at a tick where the gnss steps it goes first, so that it reads the truth of
    that tick's epoch; the connection it reads so is the only sampled one."""
    s = _scenario(tmp_path, {"nav": "0.005", "gnss": "0.1", "truth": "0.005"},
                  ["truth.y -> gnss.u", "gnss.y -> nav.u", "truth.y -> nav.v"], stop="1")
    schedule = make_schedule(s)
    assert schedule.order == ("truth", "gnss", "nav")
    assert [str(c) for c in schedule.sampled] == ["truth.y -> gnss.u"]
    assert schedule.due(0) == ["gnss", "truth", "nav"] and schedule.due(20) == ["gnss", "truth", "nav"]
    assert schedule.due(1) == ["truth", "nav"]
    assert schedule.epoch_lags(jacobi=True) == {"truth": 0, "gnss": 20, "nav": 1}   # nav follows the truth


def _walked(schedule, jacobi, recorded):
    """What :meth:`Schedule.walk` hands an engine, the units being the component names."""
    calls = []
    ticks = [(tick, t, list(actions)) for tick, t, actions in schedule.walk(
        {name: name for name in schedule.periods}, jacobi, recorded,
        lambda tick: calls.append(("record", tick)), lambda done, total: calls.append(("progress", done, total)))]
    return ticks, calls


def test_walk_reads_before_each_step_or_all_first_and_cuts_the_last_step(tmp_path):
    """fast (0.5 s) → slow (1.5 s), stop 2 s (4 ticks): slow steps at ticks 0 and 3, the second
    step cut to the one tick left; Gauss-Seidel reads each just before its step, Jacobi
    reads every due component first."""
    schedule = make_schedule(_scenario(tmp_path, {"fast": "0.5", "slow": "1.5"}, ["fast.y -> slow.u"], stop="2"))
    gauss_seidel, _ = _walked(schedule, False, schedule.recorded())
    jacobi, _ = _walked(schedule, True, schedule.recorded())
    # slow samples fast at its step start: it goes first at a tick where both step
    assert gauss_seidel[0] == (0, 0.0, [(READ, "slow", 1.5), (STEP, "slow", 1.5),
                                        (READ, "fast", 0.5), (STEP, "fast", 0.5)])
    assert jacobi[0] == (0, 0.0, [(READ, "slow", 1.5), (READ, "fast", 0.5),
                                  (STEP, "slow", 1.5), (STEP, "fast", 0.5)])
    assert gauss_seidel[1] == (1, 0.5, [(READ, "fast", 0.5), (STEP, "fast", 0.5)])
    assert gauss_seidel[3] == (3, 1.5, [(READ, "slow", 0.5), (STEP, "slow", 0.5),
                                        (READ, "fast", 0.5), (STEP, "fast", 0.5)])
    assert [t for _, t, _ in gauss_seidel] == [0.0, 0.5, 1.0, 1.5]


def test_walk_records_the_rows_asked_for_after_their_tick(tmp_path):
    schedule = make_schedule(_scenario(tmp_path, {"a": "0.1"}, stop="1", output_interval=Fraction(4, 10)))
    _, calls = _walked(schedule, False, schedule.recorded())
    assert [c[1] for c in calls if c[0] == "record"] == [4, 8, 10]   # row 0 is the engine's, at the start
    assert calls[-2:] == [("record", 10), ("progress", 10, 10)]
    _, lagged = _walked(schedule, False, schedule.recorded(3))
    assert [c[1] for c in lagged if c[0] == "record"] == [3, 4, 7, 8, 10]
