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

from insfmu import analysis, ssp
from insfmu.master import run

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
    (insfmu.pythonfmu_layer): without the balance this process crashed after 13 instances."""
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
    navigation at that epoch, where the chain's inputs are the same numbers (the GNSS fixes
    differ: the Gnss measures the truth of its step's start, so compare before the first)."""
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
