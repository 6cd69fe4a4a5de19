"""What crosses the FMI boundary: the flat port arrays behind a product FMU's variables,
the master's transfers between buffers, and the kernel cache shared by copies of a source."""
import os
import subprocess
import sys
import textwrap
from fractions import Fraction

import numpy as np
from conftest import component, link
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from insfmu.cosim import master
from insfmu.cosim.scenario import Scenario
from insfmu.fmi.ports import Port, PortArrays
from nav_fmu.ports import StrapdownPorts


def test_port_arrays_lay_out_each_kind_in_variable_order_with_views_that_share_it():
    ports = {"a": Port(3), "n": Port(None, int), "b": Port(None), "ok": Port(2, bool), "c": Port(2)}
    arrays = PortArrays(ports, 4)
    assert {kind: a.shape for kind, a in arrays.flat.items()} == {float: (4, 6), int: (4, 1), bool: (4, 2)}
    assert arrays.column == {"a": (float, 0), "n": (int, 0), "b": (float, 3), "ok": (bool, 0), "c": (float, 4)}
    arrays.views["c"][2] = [7.0, 8.0]
    arrays.views["b"][1] = 5.0
    assert arrays.flat[float][2, 4:6].tolist() == [7.0, 8.0] and arrays.flat[float][1, 3] == 5.0
    assert arrays.views["b"].shape == (4,) and arrays.views["ok"].dtype == bool


def _strapdown(product_fmus):
    path = product_fmus / "Strapdown.fmu"
    model = read_model_description(str(path))
    fmu = FMU2Slave(guid=model.guid, unzipDirectory=str(master._unzipped(path)),
                    modelIdentifier=model.coSimulation.modelIdentifier, instanceName="s")
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in model.modelVariables}


def test_fmi_get_and_set_in_any_order_and_mixed_with_parameters(product_fmus):
    fmu, vr = _strapdown(product_fmus)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        # inputs in an order of our own, not the declaration's; read back element by element
        names = ["fix_v_i[2]", "dv_b[3]", "fix_r_i[1]", "dtheta_b[1]"]
        fmu.setReal([vr[n] for n in names], [1.5, -2.5, 3.5, 4.5])
        assert [fmu.getReal([vr[n]])[0] for n in names] == [1.5, -2.5, 3.5, 4.5]
        fmu.setInteger([vr["fix_count"]], [3])
        assert fmu.getInteger([vr["fix_count"]]) == [3]
        fmu.exitInitializationMode()
        # the outputs are the block's initial state; a parameter mixed in reads through pythonfmu
        expected = StrapdownPorts.parameters()
        r = [expected[f"initial_r_i[{k}]"][0] + expected[f"initial_r_error_i[{k}]"][0] for k in (1, 2, 3)]
        forward = fmu.getReal([vr["r_i[1]"], vr["r_i[2]"], vr["r_i[3]"]])
        backward = fmu.getReal([vr["r_i[3]"], vr["initial_r_i[1]"], vr["r_i[1]"]])
        assert forward == r
        assert backward == [r[2], expected["initial_r_i[1]"][0], r[0]]
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_master_carries_fanned_out_connections_each_from_its_own_source(test_fmus):
    """One output to two FMUs, another output to a third: each input gets its own source's
    value at every step (the transfers must not mix buffers)."""
    components = (component(test_fmus, "s1", "Signal", outputs=("y",), parameters={"amplitude": 1.0}),
                  component(test_fmus, "s2", "Signal", outputs=("y",), parameters={"amplitude": 2.0, "phase": 1.0}),
                  component(test_fmus, "g", "Gain", inputs=("u",), outputs=("y",), parameters={"k": 3.0}),
                  component(test_fmus, "c", "Counter", inputs=("u",), outputs=("seen",)),
                  component(test_fmus, "i", "Integrator", inputs=("u",), outputs=("x",)))
    scenario = Scenario("fan", components, (link("s1.y -> c.u"), link("s2.y -> g.u"), link("s1.y -> i.u")),
                        stop_time=Fraction(1), base_step=Fraction(1, 100))
    result = master.run(scenario)
    s1, s2, g, seen = (result.column(n) for n in ("s1.y", "s2.y", "g.y", "c.seen"))
    assert np.array_equal(g[1:], 3.0 * s2[1:]) and np.array_equal(seen[1:], s1[1:])
    assert np.abs(s1 - s2).max() > 0.5


def test_kernel_cache_is_shared_by_copies_of_a_source_and_follows_its_callees(tmp_path):
    """Two folders with the same kernel source: the second process loads what the first
    compiled; editing a kernel the cached one calls compiles it again."""
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "callee.py").write_text(textwrap.dedent("""
            from insfmu.numerics.jit import kernel
            @kernel
            def twice(x):
                return 2.0 * x
            """))
        (tmp_path / folder / "caller.py").write_text(textwrap.dedent("""
            from insfmu.numerics.jit import kernel
            from callee import twice
            @kernel
            def caller(x):
                return twice(x) + 1.0
            """))
    probe = ("import sys; sys.path.insert(0, sys.argv[1]); import caller; "
             "print(caller.caller(1.0), sum(caller.caller.stats.cache_hits.values()))")
    environment = {**os.environ, "INSFMU_CACHE": str(tmp_path / "cache")}

    def run(folder):
        out = subprocess.run([sys.executable, "-c", probe, str(tmp_path / folder)], env=environment,
                             capture_output=True, text=True, check=True).stdout.split()
        return float(out[0]), int(out[1])

    assert run("a") == (3.0, 0)   # compiled
    assert run("b") == (3.0, 1)   # the same source elsewhere: loaded
    callee = tmp_path / "b" / "callee.py"
    callee.write_text(callee.read_text().replace("2.0 * x", "3.0 * x"))
    assert run("b") == (4.0, 0)   # its callee changed: compiled again


def test_a_hollow_fmu_sets_its_real_outputs_to_the_step_end(product_fmus):
    """The exchange floor of make bench: no physics, but every real output changes at every
    step (so the master sends the inputs downstream as often as in a run), the others hold."""
    trajectory = component(product_fmus, "Trajectory", "Trajectory", "0.005", parameters={"hollow": True})
    imu = component(product_fmus, "ImuSensor", "ImuSensor", "0.005", parameters={"hollow": True})
    scenario = Scenario("floor", (trajectory, imu), (), stop_time=Fraction(1, 20), base_step=Fraction(1, 200))
    result = master.run(scenario)
    for name in ("Trajectory.r_i[1]", "Trajectory.q_bi[4]", "ImuSensor.dtheta[2]", "ImuSensor.t"):
        # t + h in the FMU, the tick time from exact fractions in the master: equal to an ulp
        assert np.abs(result.column(name)[1:] - result.time[1:]).max() <= 1e-15, name
    assert not result.column("ImuSensor.valid").any()   # a boolean output keeps its start value
