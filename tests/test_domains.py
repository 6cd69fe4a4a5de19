"""Parameter domains (insfmu.fmi.domains): declared with every parameter, checked from the
interface, the same message from `insfmu validate`, `insfmu run` and the FMU itself."""
import importlib
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import component, scenario

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.batch import BLOCKS
from insfmu.fmi.domains import Domain, DomainError, check_values, integer, non_negative, one_of, positive, real

ROOT = Path(__file__).resolve().parent.parent
ALDEBARAN = ROOT / "scenarios" / "aldebaran"
SHIPPED = sorted(p.parent if p.name == "SystemStructure.ssd" else p for p in (ROOT / "scenarios").rglob("*.ssd"))


def ports_of(model: str):
    module, name = BLOCKS[model].split(":")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize("model", BLOCKS)
def test_every_parameter_has_a_domain_that_holds_its_start_value(model):
    ports = ports_of(model)
    parameters, domains = ports.parameters(), ports.domains()
    assert set(domains) == set(parameters)
    for name, (value, _, _) in parameters.items():
        assert isinstance(domains[name], Domain), name
        assert domains[name].contains(value), (name, value, domains[name].describe())


@pytest.mark.parametrize("domain, inside, outside", [
    (real(-1e3, 1e6), [-1e3, 0.0, 1e6], [-1e7, 1e6 + 1, math.nan, math.inf, True, "1"]),
    (positive(10.0), [1e-300, 10.0], [0.0, -1.0, 10.5, math.nan]),
    (non_negative(), [0.0, 1e300], [-1e-300, math.inf]),
    (integer(1, 3), [1, 3], [0, 4, 2.0, True]),
    (one_of("a", "b"), ["a"], ["c", 1]),
    (one_of(0, 1, 2, 3), [0, 3], [4, False]),
])
def test_a_domain_holds_what_it_says(domain, inside, outside):
    assert all(domain.contains(v) for v in inside)
    assert not any(domain.contains(v) for v in outside)


def test_the_message_names_the_parameter_the_value_and_the_bounds_with_their_reason():
    domains = {"release_speed": positive(12000.0, "below the escape speed")}
    with pytest.raises(DomainError) as error:
        check_values({"release_speed": math.nan}, domains, {"release_speed": "m/s"}, "Trajectory")
    assert str(error.value) == ("Trajectory.release_speed = nan: give a finite number in (0, 12000] m/s "
                                "(below the escape speed)")


#: the inputs issue 15 found running to the end with NaN (the first six), and others of
#: the ~45 that passed validate and failed in run with exit 1: (--set, what the message says)
BAD_VALUES = [
    ("Trajectory.release_speed=nan", "Trajectory.release_speed = nan: give a finite number in (0, 12000] m/s"),
    ("Trajectory.release_speed=1e9", "Trajectory.release_speed = 1000000000.0: give a finite number in (0, 12000]"),
    ("Trajectory.free_fall_gravity=nan", "Trajectory.free_fall_gravity = nan: give a finite number in (0, 10] m/s2"),
    ("Trajectory.release_altitude=-1e7", "Trajectory.release_altitude = -10000000.0: give a finite number in "
                                         "[-1000, 1e+06] m"),
    ("Strapdown.initial_r_error_i[1]=nan", "Strapdown.initial_r_error_i[1] = nan: give a finite number in "
                                           "[-100000, 100000] m"),
    ("ImuSensor.temperature_bump_c=nan", "ImuSensor.temperature_bump_c = nan: give a finite number in [-100, 100] K"),
    ("ImuSensor.temperature_bump_c=1e6", "ImuSensor.temperature_bump_c = 1000000.0: give a finite number in"),
    ("Strapdown.t_velocity_update=nan", "Strapdown.t_velocity_update = nan: give a finite number (in s)"),
    ("Trajectory.motion=warp", "Trajectory.motion = 'warp': give one of 'aldebaran', 'stationary'"),
    ("ImuSensor.preset=perfect", "ImuSensor.preset = 'perfect': give one of 'ariane5_class'"),
    ("ImuSensor.gyro_arw_deg_rt_h=-1", "ImuSensor.gyro_arw_deg_rt_h = -1.0: give a finite number in [0, 1e+06]"),
    ("ImuSensor.sample_rate_hz=0", "ImuSensor.sample_rate_hz = 0.0: give a finite number in (0, 100000] Hz"),
    ("SensorCorrection.n_units=3", "SensorCorrection.n_units = 3: give one of 1, 2"),
    ("Strapdown.coning=4-sample", "Strapdown.coning = '4-sample': give one of"),
    ("Strapdown.rate_window=0", "Strapdown.rate_window = 0: give an integer in [1, 100000]"),
    ("Gnss.fix_interval=-1", "Gnss.fix_interval = -1.0: give a finite number in (0, inf) s"),
    ("Gnss.seed=-5", "Gnss.seed = -5: give an integer in [0, 2147483647]"),
    ("Mount.linear_damping_ratio=inf", "Mount.linear_damping_ratio = inf: give a finite number in (0, inf)"),
]


@pytest.mark.parametrize("command", ["validate", "run"])
@pytest.mark.parametrize("assignment, message", BAD_VALUES)
def test_a_bad_value_is_refused_before_the_run_with_exit_2(assignment, message, command, tmp_path, capsys):
    out = ["--out", str(tmp_path / "out")] if command == "run" else []
    assert main([command, str(ALDEBARAN), "--set", assignment, *out]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"insfmu {command}: --set {assignment!r}: {message}")
    assert not (tmp_path / "out").exists()   # refused before anything ran


def test_a_bad_value_bound_in_the_scenario_names_its_file_and_line(product_fmus, tmp_path, capsys):
    bad = scenario([component(product_fmus, "Gnss", "Gnss", "0.005", {"fix_interval": -2.0})], stop="1")
    ssd = ssp.save(bad, tmp_path / "bad")
    assert main(["validate", str(ssd.parent)]) == 2
    line = next(k for k, text in enumerate(ssd.read_text().splitlines(), 1) if 'name="Gnss"' in text)
    assert capsys.readouterr().err == (f"insfmu validate: {ssd}:{line}: component 'Gnss': Gnss.fix_interval = -2.0: "
                                       f"give a finite number in (0, inf) s\n")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_scenario_passes_validate(path, capsys):
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err


def test_the_fmu_refuses_a_value_outside_its_domain_with_the_same_message(product_fmus):
    """Another master (fmpy.simulate_fmu) gets the refusal at fmi2ExitInitializationMode,
    the message logged as the preflight gives it."""
    script = (f"import fmpy, os, sys\ntry:\n    fmpy.simulate_fmu({str(product_fmus / 'Trajectory.fmu')!r}, "
              f"stop_time=0.1, start_values={{'release_speed': float('nan')}})\nexcept Exception as e:\n"
              f"    print('raised', type(e).__name__)\nsys.stdout.flush()\nos._exit(0)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    output = done.stdout + done.stderr
    assert "raised FMICallException" in output
    assert ("fmi2ExitInitializationMode: DomainError: Trajectory.release_speed = nan: give a finite number in "
            "(0, 12000] m/s") in output


def test_a_parameter_without_a_domain_cannot_be_built(monkeypatch):
    """Declaring a parameter without its domain fails the FMU's build (BlockSlave)."""
    from gnss_fmu.ports import GnssPorts
    from insfmu.fmi import slave as fmu_slave

    class Undeclared(GnssPorts):
        @classmethod
        def domains(cls):
            return {n: d for n, d in super().domains().items() if n != "latency"}

    class Slave(fmu_slave.BlockSlave):
        ports = Undeclared
        description = "a block with an undeclared domain"

    monkeypatch.setenv(fmu_slave.BUILDING, "1")
    with pytest.raises(TypeError, match="Gnss: parameter\\(s\\) latency have no domain"):
        Slave(instance_name="gnss", resources=str(ROOT))
    assert os.environ[fmu_slave.BUILDING] == "1"
