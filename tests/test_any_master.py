"""The FMUs outside our master (issue 14): each alone in fmpy.simulate_fmu with its start
values, failures as failures with their message, many failing instances in one process,
and the chain under Jacobi coupling, where every input arrives one step late per block.

Each fmpy run is a fresh process ending with os._exit, as the CLI ends: pythonfmu's
library may corrupt the heap at finalisation (README, Known limits)."""
import dataclasses
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.master import run
from insfmu.cosim.results import write_run
from insfmu.study import analysis

ROOT = Path(__file__).resolve().parent.parent

PRODUCTS = ("Trajectory", "Mount", "ImuSensor", "SensorCorrection", "Strapdown", "Gnss")


def _python(script: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", script + "\nimport os, sys\nsys.stdout.flush()\nos._exit(0)\n"],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("name", PRODUCTS)
def test_every_fmu_runs_alone_in_fmpy_to_10_s_on_its_start_values(product_fmus, name):
    """(One process per FMU: fmpy deletes an FMU's extracted folder after its run, and the
    FMUs of one process share the bundled code of the first one loaded, issue 15.)"""
    script = f"""
import fmpy
result = fmpy.simulate_fmu({str(product_fmus / (name + ".fmu"))!r}, stop_time=10.0, step_size=0.005,
                           output_interval=0.005)
print("rows", len(result), "last", repr(float(result["time"][-1])))
"""
    done = _python(script)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    words = done.stdout.split()
    assert int(words[words.index("rows") + 1]) == 2001 and float(words[words.index("last") + 1]) == 10.0


def test_an_fmu_alone_measures_and_navigates_on_its_own_clock(product_fmus):
    """Unconnected epoch inputs (NaN, their start value) are the FMU's step ends: the
    Strapdown falls freely from its release state (9.8 m/s² to 1 %), the Gnss tags its
    fixes with k·fix_interval."""
    script = f"""
import fmpy, numpy as np
sd = fmpy.simulate_fmu({str(product_fmus)!r} + "/Strapdown.fmu", stop_time=2.0, step_size=0.005, output_interval=0.5,
                       start_values={{"hybridisation": "free"}})
v = np.array([[row["v_i[1]"], row["v_i[2]"], row["v_i[3]"]] for row in sd])
print("dv", np.linalg.norm(v[-1] - v[0]) / 2.0, "t", sd["t"][-1])
gnss = fmpy.simulate_fmu({str(product_fmus)!r} + "/Gnss.fmu", stop_time=40.0, step_size=0.005, output_interval=0.005)
print("fixes", gnss["fix_count"][-1], "last", gnss["fix_t"][-1])
"""
    done = _python(script)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    words = done.stdout.split()
    assert float(words[words.index("dv") + 1]) == pytest.approx(9.8, rel=0.01)
    assert float(words[words.index("t") + 1]) == 2.0
    # epochs 0, 1, … 39 s released by 40 s (the 40 s fix is due at 40 s + latency)
    assert int(words[words.index("fixes") + 1]) == 40 and float(words[words.index("last") + 1]) == 39.0


def test_a_bad_parameter_makes_simulate_fmu_raise_and_print_its_message(product_fmus):
    script = f"""
import fmpy
from fmpy.fmi1 import FMICallException
try:
    fmpy.simulate_fmu({str(product_fmus)!r} + "/Gnss.fmu", stop_time=1.0, step_size=0.005,
                      start_values={{"fix_interval": -1.0}})
    print("no exception")
except FMICallException as error:
    print("raised:", error)
"""
    done = _python(script)
    assert done.returncode == 0, done.stderr[-2000:]
    # fmpy's logger prints the message, although simulate_fmu did not set loggingOn
    assert "Gnss.fix_interval = -1.0: give a finite number in (0, inf) s" in done.stdout   # its domain
    assert "raised: fmi2ExitInitializationMode failed with status 4 (fatal)" in done.stdout


def test_a_hundred_failing_instances_in_one_process_do_not_crash_it(product_fmus):
    """pythonfmu's exception path releases references it does not own
    (insfmu.fmi.pythonfmu_layer): without the balance this process crashed after 13 instances."""
    script = f"""
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
unzipped = extract({str(product_fmus)!r} + "/Strapdown.fmu")
model = read_model_description(unzipped)
vr = {{v.name: v.valueReference for v in model.modelVariables}}
failed = 0
for k in range(100):
    fmu = FMU2Slave(guid=model.guid, unzipDirectory=unzipped, modelIdentifier=model.coSimulation.modelIdentifier,
                    instanceName=f"sd{{k}}")
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0, stopTime=10.0)
    fmu.enterInitializationMode()
    if k % 2:
        fmu.setReal([vr["loop_tolerance"]], [-1.0])
    try:
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 0.005)
        fmu.setReal([vr["t_imu"]], [0.02])   # a gap: samples missed
        fmu.doStep(0.005, 0.005)
    except FMICallException as error:
        failed += error.status == 4
    try:
        fmu.doStep(0.01, 0.005)               # after the failure
    except FMICallException as error:
        failed += error.status == 4
    fmu.freeInstance()
print("failed", failed)
"""
    done = _python(script)
    assert done.returncode == 0, f"exit {done.returncode}: {done.stderr[-2000:]}"
    assert "failed 200" in done.stdout
    assert "samples were missed; step the Strapdown at least every 0.005 s" in done.stdout
    assert "loop_tolerance = -1.0: give a finite number in (0, inf) m" in done.stdout   # its domain
    assert "cannot step after the failure" in done.stdout


def test_the_chain_under_jacobi_takes_each_input_at_its_epoch(product_fmus):
    """Jacobi coupling hands every connection over one step late: the Strapdown, four blocks
    down the chain, holds the navigation of t − 4 h at t, and it equals the Gauss-Seidel
    navigation at that epoch, where the chain's inputs are the same numbers."""
    loaded = ssp.load(ROOT / "scenarios" / "aldebaran")
    scenario = dataclasses.replace(loaded, stop_time=Fraction(10), output_interval=Fraction(1, 200))
    jacobi, gauss_seidel = run(scenario, jacobi=True), run(scenario)
    h = 0.005
    epochs = jacobi.column("Strapdown.t")
    assert np.allclose(epochs[4:], jacobi.time[4:] - 4 * h, rtol=0, atol=1e-9)
    assert np.all(epochs[:5] == 0.0)   # held at the start, no interval
    for name in ("Strapdown.r_i[1]", "Strapdown.v_i[2]", "Strapdown.q_bi[4]"):
        assert np.array_equal(jacobi.column(name)[4:], gauss_seidel.column(name)[:-4]), name
    # the report judges the Jacobi navigation against the truth of its own epoch: its
    # errors are the Gauss-Seidel run's (to the bit before the first fix)
    late, timely = (analysis.errors(["time", *r.columns], np.column_stack([r.time, r.values])) for r in
                    (jacobi, gauss_seidel))
    assert np.array_equal(late.time[4:], timely.time[:-4])   # rows 0-3 hold the start's epoch too
    for name in ("position_i", "velocity_i", "attitude_b", "rate_b", "velocity_increment_i"):
        assert np.array_equal(getattr(late, name)[4:], getattr(timely, name)[:-4]), name


def test_a_jacobi_run_records_a_row_where_the_navigation_holds_each_recorded_epoch():
    """Rows every 0.5 s, and 4 ticks after each: the Strapdown's epochs there are the
    recorded times, and the report's errors are at exactly those."""
    loaded = ssp.load(ROOT / "scenarios" / "aldebaran")
    result = run(dataclasses.replace(loaded, stop_time=Fraction(2), output_interval=Fraction(1, 2)), jacobi=True)
    assert result.time.tolist() == [0.0, 0.02, 0.5, 0.52, 1.0, 1.02, 1.5, 1.52, 2.0]
    e = analysis.errors(["time", *result.columns], np.column_stack([result.time, result.values]))
    assert e.time.tolist() == [0.0, 0.0, 0.5, 1.0, 1.5]   # the last 0.02 s of the run have no row


# -- multi-rate: the Gnss at its own rate, a truth faster than the sensor ----------------------
def _steps(scenario, steps: dict[str, str], stop: float, **kwargs):
    """``scenario`` over 0–``stop`` s with the components' steps of ``steps`` [s] (the base
    step their greatest common divisor)."""
    return dataclasses.replace(scenario, stop_time=Fraction(stop), base_step=None, components=tuple(
        dataclasses.replace(c, step=Fraction(steps[c.name])) if c.name in steps else c
        for c in scenario.components), **kwargs)


def _errors(result):
    return analysis.errors(["time", *result.columns], np.column_stack([result.time, result.values]))


def test_the_gnss_at_its_own_rate_gives_the_navigation_of_the_ins_rate(product_fmus):
    """0–45 s (fixes from 35 s): the Gnss stepped at 5 ms, at 0.1 s (the scenario's) and at
    1 s measures the truth of the epochs k s (a slower block samples its source at its step
    start) and the Strapdown applies each fix at its arrival fix_t + 0.1 s, however early it
    sees it: the navigation is the same to the bit, and under Jacobi coupling its errors
    are the Gauss-Seidel ones at every epoch."""
    loaded = ssp.load(ROOT / "scenarios" / "aldebaran")
    runs = {step: run(_steps(loaded, {"Gnss": step}, 45)) for step in ("0.005", "0.1", "1")}
    default = runs["0.1"]
    assert default.column("Strapdown.fixes_used")[-1] == 10
    assert default.column("Strapdown.fix_latency")[-1] == pytest.approx(0.1, abs=1e-9)
    for step, other in runs.items():
        for name in default.columns:
            if name.startswith("Strapdown."):
                assert np.array_equal(other.column(name), default.column(name)), (step, name)
    late, timely = _errors(run(_steps(loaded, {}, 45), jacobi=True)), _errors(default)
    common, i, j = np.intersect1d(late.time, timely.time, return_indices=True)
    assert len(common) == len(timely.time) - 1   # the stop's epoch is reached 4 ticks after the stop
    for name in ("position_i", "velocity_i", "attitude_b"):
        assert np.array_equal(getattr(late, name)[i], getattr(timely, name)[j]), name


def test_a_truth_faster_than_the_sensor_is_a_scenario_setting(product_fmus, tmp_path, capsys):
    """The Trajectory and the Mount at 1 ms, the sensor and the navigation at 5 ms: under
    Gauss-Seidel the ImuSensor samples the Mount at its step start (epochs k·5 ms, one step
    behind the tick), the report pairs each navigation epoch with its truth, and the errors
    are those of the 5 ms truth to 1e-9 m (the truth's integrals rounded at other steps);
    a 300 Hz, 0.5 g engine line on the Mount, which a 5 ms truth cannot carry, reaches the
    navigation as motion: its velocity changes by the line's integral, at most 2A/(2πf)
    (the phase is drawn). Under
    Jacobi the sensor's first sample is 4 ms (the Mount lags 1 ms), its grid 4 + 5k ms: off
    the recorded one, which the report says instead of judging nothing."""
    loaded = ssp.load(ROOT / "scenarios" / "aldebaran")
    fast = {"Trajectory": "0.001", "Mount": "0.001"}
    reference, fine = _errors(run(_steps(loaded, {}, 5))), _errors(run(_steps(loaded, fast, 5)))
    common, i, j = np.intersect1d(reference.time, fine.time, return_indices=True)
    assert len(common) == len(reference.time) - 1     # the stop's epoch is reached one step later
    assert np.max(np.abs(fine.position_i[j] - reference.position_i[i])) < 1e-9
    line = loaded.with_parameters({"Mount": {"vibration_sine_lines": "300 0.5 1 0 10"}})
    shaken = _errors(run(_steps(line, fast, 5)))
    common, i, j = np.intersect1d(reference.time, shaken.time, return_indices=True)
    moved = np.max(np.abs(shaken.velocity_i[j] - reference.velocity_i[i]))
    assert 1e-5 < moved < 2 * 0.5 * 9.80665 / (2 * np.pi * 300)
    jacobi = run(_steps(line, fast, 5), jacobi=True)
    epochs = jacobi.column("Strapdown.t")
    moved = epochs[epochs > 0]
    assert np.allclose(np.round((moved - 0.004) / 0.005) * 0.005 + 0.004, moved, rtol=0, atol=1e-9)
    with pytest.raises(analysis.UnpairedEpochs, match=r"no epoch of Strapdown.t after the start has a truth row"):
        _errors(jacobi)
    write_run(tmp_path / "jacobi", jacobi)
    assert main(["report", str(tmp_path / "jacobi")]) == 2
    assert "cannot report: no epoch of Strapdown.t after the start has a truth row" in capsys.readouterr().err
