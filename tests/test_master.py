"""The master against closed forms: sample-and-hold error order, Gauss-Seidel vs Jacobi,
multi-rate call counts, seeds, determinism and FMU failures."""
import math
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import component, scenario

from insfmu.cosim.master import SimulationError, run
from insfmu.fmi.seeding import component_seed

OMEGA = 2.0


def _double_integrator(fmus, h, stop="5", jacobi=False):
    """u = sin(ωt) → x1 = ∫u → x2 = ∫x1, all at step h."""
    s = scenario([component(fmus, "src", "Signal", h, {"omega": OMEGA}, outputs=("y",)),
                  component(fmus, "int1", "Integrator", h, inputs=("u",), outputs=("x",)),
                  component(fmus, "int2", "Integrator", h, inputs=("u",), outputs=("x",))],
                 ["src.y -> int1.u", "int1.x -> int2.u"], stop)
    return run(s, jacobi=jacobi)


@pytest.mark.parametrize("jacobi", [False, True])
def test_double_integrator_matches_closed_form_to_first_order(test_fmus, jacobi):
    """Sample and hold is a rectangle rule: Gauss-Seidel reads u(t+h) (right point), Jacobi
    u(t) (left point); the error of x1 = ∫sin ωt is ±(h/2)(u(T) − u(0)) + O(h²)."""
    T = 5.0
    x1 = (1 - math.cos(OMEGA * T)) / OMEGA
    x2 = T / OMEGA - math.sin(OMEGA * T) / OMEGA ** 2
    errors = []
    for h in ("0.01", "0.005"):
        result = _double_integrator(test_fmus, h, jacobi=jacobi)
        e1 = result.column("int1.x")[-1] - x1
        sign = -1 if jacobi else 1
        assert e1 == pytest.approx(sign * float(Fraction(h)) / 2 * math.sin(OMEGA * T), rel=0.05)
        errors.append(abs(result.column("int2.x")[-1] - x2))
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.1)  # first order in h


def test_jacobi_is_gauss_seidel_delayed_by_one_step(test_fmus):
    s = scenario([component(test_fmus, "src", "Signal", "0.1", {"omega": 3.0}, outputs=("y",)),
                  component(test_fmus, "gain", "Gain", "0.1", {"k": 2.5}, inputs=("u",), outputs=("y",))],
                 ["src.y -> gain.u"], "2")
    gs, jacobi = run(s), run(s, jacobi=True)
    y_src = gs.column("src.y")
    assert np.array_equal(gs.column("gain.y"), 2.5 * y_src)
    assert np.array_equal(jacobi.column("gain.y")[1:], 2.5 * y_src[:-1])
    assert jacobi.column("gain.y")[0] == gs.column("gain.y")[0]


def test_slow_component_is_stepped_200_times_fewer_and_holds_its_input(test_fmus):
    s = scenario([component(test_fmus, "fast", "Signal", "0.005", outputs=("y",)),
                  component(test_fmus, "slow", "Counter", "1", inputs=("u",))],
                 ["fast.y -> slow.u"], "100", output_interval=Fraction(1))
    result = run(s)
    assert result.step_counts == {"fast": 20000, "slow": 100}
    assert np.array_equal(result.column("slow.n"), np.arange(101))
    # Gauss-Seidel: the slower counter steps first and samples its source at its step start t
    t = np.arange(100.0)
    assert np.allclose(result.column("slow.seen")[1:], np.sin(t), rtol=0, atol=1e-12)


def test_output_interval_sets_the_recorded_rows(test_fmus):
    s = scenario([component(test_fmus, "src", "Signal", "0.01", outputs=("y",))], stop="1",
                 output_interval=Fraction("0.25"), recorded=("src.*",))
    result = run(s)
    assert result.time.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert result.columns == ["src.y"]


def test_unknown_recorded_pattern_is_refused(test_fmus):
    s = scenario([component(test_fmus, "src", "Signal", "0.5")], recorded=("src.nothing",))
    with pytest.raises(SimulationError, match="'src.nothing' matches no output"):
        run(s)


def test_components_get_seeds_from_run_seed_and_name(test_fmus):
    """The master sets the run seed on every free ``seed``; each FMU draws from
    component_seed(its seed, its instance name), the component's name."""
    s = scenario([component(test_fmus, "a", "Counter", "0.5"), component(test_fmus, "b", "Counter", "0.5"),
                  component(test_fmus, "c", "Counter", "0.5", {"seed": 7})], seed=11)
    result = run(s)
    assert result.column("a.seed_out")[0] == component_seed(11, "a")
    assert result.column("b.seed_out")[0] == component_seed(11, "b")
    assert component_seed(11, "a") != component_seed(11, "b") != component_seed(12, "b")
    assert result.column("c.seed_out")[0] == component_seed(7, "c")  # an explicit binding is c's run seed


def test_same_scenario_gives_bit_identical_results(test_fmus):
    first, second = _double_integrator(test_fmus, "0.01", "1"), _double_integrator(test_fmus, "0.01", "1")
    assert first.values.tobytes() == second.values.tobytes()


def _faulty(fmus, mode):
    return scenario([component(fmus, "src", "Signal", "0.1", outputs=("y",)),
                     component(fmus, "bad", "Faulty", "0.1", {"mode": mode, "t_fail": 0.5})], stop="1")


def test_exception_in_an_fmu_names_component_call_time_and_message(test_fmus):
    with pytest.raises(SimulationError) as caught:
        run(_faulty(test_fmus, 1))
    message = str(caught.value)
    # pythonfmu 0.7 returns fmi2Fatal for every Python exception (insfmu.fmi.pythonfmu_layer)
    assert "component 'bad': fmi2DoStep at t = 0.5 s returned fmi2Fatal" in message
    assert "RuntimeError: deliberate failure at t = 0.5" in message
    assert caught.value.partial.time[-1] == pytest.approx(0.5)


def test_discard_ends_the_run_with_a_message(test_fmus):
    with pytest.raises(SimulationError) as caught:
        run(_faulty(test_fmus, 2))
    message = str(caught.value)
    assert "fmi2DoStep at t = 0.5 s returned fmi2Discard (the FMU refused the step)" in message
    assert "cannot step from t = 0.5" in message


def test_failure_at_initialisation_is_reported(test_fmus):
    with pytest.raises(SimulationError, match=r"(?s)fmi2ExitInitializationMode at t = 0 s returned fmi2Fatal.*"
                                              r"ValueError: parameter t_fail: bad value for the test"):
        run(_faulty(test_fmus, 3))


def test_failure_while_instantiating_is_reported(test_fmus, monkeypatch):
    monkeypatch.setenv("FAULTY_FAIL_INIT", "1")
    with pytest.raises(SimulationError, match=r"(?s)'bad': fmi2ExitInitializationMode at t = 0 s returned fmi2Fatal.*"
                                              r"RuntimeError: cannot declare the interface"):
        run(_faulty(test_fmus, 0))


def test_runs_follow_each_other_in_one_fresh_process(product_fmus):
    """pythonfmu imports a slave once per process; a second run must find its files (the
    Trajectory slave reads its .ssv beside it: this crashed when each run extracted the
    FMUs to a folder deleted afterwards)."""
    script = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from pathlib import Path
from conftest import component, scenario
from insfmu.cosim.interrupts import leave
from insfmu.cosim.master import run
fmus = Path({str(product_fmus)!r})
for _ in range(3):
    result = run(scenario([component(fmus, "Trajectory", "Trajectory", "0.5")], stop="5"))
print(result.column("Trajectory.t")[-1])
leave(0)  # as the CLI leaves: pythonfmu's library may corrupt the heap at finalisation
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert float(done.stdout) == 5.0


def test_outputs_that_go_non_finite_fail_the_run_naming_the_first(test_fmus):
    """y = 1e308 (1 + sin t) overflows to inf once sin t > 0.797: first at t = 1.0 on a 0.1 s
    grid; the partial result ends with that row."""
    s = scenario([component(test_fmus, "src", "Signal", "0.1", {"amplitude": 1e308, "offset": 1e308},
                            outputs=("y",))], stop="2000")
    with pytest.raises(SimulationError, match=r"^the outputs went non-finite: src.y = inf at t = 1 s \(the first "
                                              r"recorded value that is not finite\); the run stops there$") as error:
        run(s)
    partial = error.value.partial
    assert partial.time[-1] == pytest.approx(1.0) and np.isinf(partial.values[-1, 0])
    assert np.isfinite(partial.values[:-1]).all() and len(partial.time) == 11


def test_the_non_finite_check_finds_a_value_in_the_last_rows_too(test_fmus):
    """Fewer rows than one check block (FINITE_CHECK_ROWS): the check at the end finds it."""
    s = scenario([component(test_fmus, "src", "Signal", "0.1", {"amplitude": 1e308, "offset": 1e308},
                            outputs=("y",))], stop="1.5")
    with pytest.raises(SimulationError, match="src.y = inf at t = 1 s"):
        run(s)
