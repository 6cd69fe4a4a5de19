"""A non-Python FMI host: tests/c_host/host.c, compiled here with the system C compiler
against fmpy's FMI 2.0 headers, runs Trajectory → ImuSensor over the first second of the
default scenario (its steps, parameters and seed) with the environment of
``insfmu info --host-env`` (insfmu.fmi.host_env); fmpy runs the same two FMUs the same way in
this process. Same code, same inputs: the outputs must be equal bit for bit.

Skipped when there is no C compiler, unless INSFMU_REQUIRE_CC=1 (CI sets it when it has
one), and when this Python cannot serve a non-Python host (no shared libpython)."""
from __future__ import annotations

import os
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from insfmu.cosim import master, ssp
from insfmu.cosim.schedule import make_schedule
from insfmu.fmi.host_env import host_environment
from insfmu.fmi.seeding import component_seed

HOST_C = Path(__file__).parent / "c_host" / "host.c"
SCENARIO = Path(__file__).parent.parent / "scenarios" / "aldebaran"
ORDER = ("Trajectory", "ImuSensor")  # the Gauss-Seidel order of the scenario
STEPS = 200  # 1 s
#: the scenario's Trajectory → Mount → ImuSensor, without the Mount (rigid by default:
#: a bit-for-bit pass-through, tests/test_mount.py)
LINKS = [(f"{x}[{k}]", f"{x}[{k}]") for x in ("f_b", "omega_ib_b", "domega_ib_b", "theta_b", "nu_b")
         for k in (1, 2, 3)] + [("t", "t_in")]
IMU_OUTPUTS = [f"{x}[{k}]" for x in ("dtheta", "dv", "omega_meas", "f_meas") for k in (1, 2, 3)] + \
    ["temperature_measured", "temperature_true", "t"]
#: what is compared at every communication point, after the time: the ImuSensor's outputs,
#: the Trajectory's outputs and the ImuSensor's inputs as it holds them (read back)
PRINTED = [("ImuSensor", name) for name in IMU_OUTPUTS] + [("Trajectory", source) for source, _ in LINKS] + \
    [("ImuSensor", target) for _, target in LINKS]


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        if os.environ.get("INSFMU_REQUIRE_CC") == "1":
            pytest.fail("INSFMU_REQUIRE_CC=1 but there is no C compiler (cc or gcc) on PATH (apt-get install gcc)")
        pytest.skip("no C compiler (cc or gcc) on PATH: tests/c_host/host.c cannot be built "
                    "(apt-get install gcc; INSFMU_REQUIRE_CC=1 makes this a failure)")
    headers = Path(fmpy.__file__).parent / "c-code"
    assert (headers / "fmi2FunctionTypes.h").is_file(), f"fmpy ships no FMI 2.0 headers in {headers}"
    executable = tmp_path_factory.mktemp("c_host") / "host"
    built = subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{headers}",
                            "-o", str(executable), str(HOST_C), "-ldl"], capture_output=True, text=True)
    assert built.returncode == 0, f"{compiler} could not build {HOST_C}:\n{built.stderr}"
    return executable


@pytest.fixture(scope="module")
def case(product_fmus):
    """The two FMUs (model description, unzipped folder) and their parameters, as the
    default scenario gives them, with 1/200 s steps."""
    scenario = ssp.load(SCENARIO)
    components = {c.name: c for c in scenario.components}
    fmus, parameters = {}, {}
    for name in ORDER:
        assert components[name].step == Fraction(1, 200), f"{SCENARIO}: {name} no longer steps at 200 Hz"
        path = product_fmus / f"{name}.fmu"
        model = read_model_description(str(path))
        fmus[name] = model, master._unzipped(path)
        variables = {v.name: v for v in model.modelVariables}
        bound = dict(components[name].parameters)
        if "seed" in variables and "seed" not in bound:  # as the master gives it
            bound["seed"] = component_seed(scenario.seed, name)
        parameters[name] = {variables[n].valueReference: (variables[n].type, value) for n, value in bound.items()}
        assert all(kind in ("Real", "Integer") for kind, _ in parameters[name].values()), \
            f"host.c sets Real and Integer parameters only; the scenario binds {bound} to {name}"
    order = make_schedule(scenario).order
    assert order.index("Trajectory") < order.index("ImuSensor"), f"{SCENARIO}: order {order}"
    return fmus, parameters


def vr(fmus, name: str, variable: str) -> int:
    return next(v.valueReference for v in fmus[name][0].modelVariables if v.name == variable)


def setup_text(fmus, parameters, libpython: str, extra: dict | None = None) -> str:
    """The host's setup file (see the top of host.c); ``extra`` adds parameters."""
    lines = [f"libpython {libpython}", "step 1 200", f"steps {STEPS}"]
    for name in ORDER:
        model, folder = fmus[name]
        lines.append(f"fmu {name} {folder} {model.coSimulation.modelIdentifier} {model.guid}")
        for ref, (kind, value) in {**parameters[name], **(extra or {}).get(name, {})}.items():
            lines.append(f"{kind.lower()} {name} {ref} {value!r}")
    lines += [f"link Trajectory {vr(fmus, 'Trajectory', a)} ImuSensor {vr(fmus, 'ImuSensor', b)}" for a, b in LINKS]
    lines += [f"print {name} {vr(fmus, name, variable)}" for name, variable in PRINTED]
    return "\n".join(lines) + "\n"


def run_host(host: Path, tmp_path: Path, text: str, environment: dict[str, str]):
    setup = tmp_path / "setup.txt"
    setup.write_text(text)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME", "PYTHONPATH", "LD_PRELOAD")}
    return subprocess.run([str(host), str(setup)], capture_output=True, text=True, env={**env, **environment},
                          timeout=600)


def run_fmpy(fmus, parameters) -> np.ndarray:
    """What host.c does, through fmpy in this process: a row per communication point."""
    slaves = {}
    for name in ORDER:
        model, folder = fmus[name]
        slave = FMU2Slave(guid=model.guid, unzipDirectory=str(folder),
                          modelIdentifier=model.coSimulation.modelIdentifier, instanceName=name)
        slave.instantiate(visible=False, loggingOn=True)
        slave.setupExperiment(startTime=0.0, stopTime=STEPS / 200)
        slave.enterInitializationMode()
        for ref, (kind, value) in parameters[name].items():
            (slave.setInteger if kind == "Integer" else slave.setReal)([ref], [value])
        slaves[name] = slave
    sources = [vr(fmus, "Trajectory", a) for a, _ in LINKS]
    targets = [vr(fmus, "ImuSensor", b) for _, b in LINKS]
    printed = [(slaves[name], vr(fmus, name, variable)) for name, variable in PRINTED]

    def write_inputs():
        slaves["ImuSensor"].setReal(targets, slaves["Trajectory"].getReal(sources))

    def row(t):
        return [t] + [slave.getReal([ref])[0] for slave, ref in printed]

    slaves["Trajectory"].exitInitializationMode()
    write_inputs()
    slaves["ImuSensor"].exitInitializationMode()
    rows = [row(0.0)]
    try:
        for n in range(STEPS):
            t = n / 200  # one correctly rounded division, as host.c and the master
            slaves["Trajectory"].doStep(t, 1 / 200)
            write_inputs()
            slaves["ImuSensor"].doStep(t, 1 / 200)
            rows.append(row((n + 1) / 200))
    finally:
        for slave in slaves.values():  # freed as the master frees them: the library stays loaded
            slave.terminate()
            slave.fmi2FreeInstance(slave.component)
            slave.component = None
    return np.array(rows)


def first_difference(a: np.ndarray, b: np.ndarray) -> str:
    row, column = np.argwhere(a.view(np.int64) != b.view(np.int64))[0]
    label = "time" if column == 0 else ".".join(PRINTED[column - 1])
    return f"first at t = {float(a[row, 0])!r}, {label}: C {float(a[row, column])!r}, fmpy {float(b[row, column])!r}"


def test_c_host_runs_the_fmus_bit_for_bit_as_fmpy(host, case, tmp_path):
    fmus, parameters = case
    environment = host_environment()
    if environment.problems:
        pytest.skip(f"this Python cannot serve a non-Python host: {'; '.join(environment.problems)}")
    reference = run_fmpy(fmus, parameters)  # first: it compiles the kernels if the cache lacks them
    done = run_host(host, tmp_path, setup_text(fmus, parameters, environment.libpython), environment.variables())
    assert done.returncode == 0, f"host.c exited {done.returncode}:\n{done.stderr[-3000:]}"
    table = np.array([[float(x) for x in line.split()] for line in done.stdout.splitlines()])
    assert table.shape == (STEPS + 1, 1 + len(PRINTED)), done.stdout[:2000]
    times = np.arange(STEPS + 1) / 200
    assert np.array_equal(table[:, 0], times)
    column = {label: table[:, k + 1] for k, label in enumerate(PRINTED)}
    # both FMUs stepped from t_n by 1/200 s (their epoch t is the step's end, t_n + h), and the
    # outputs are not trivial
    for name in ORDER:
        assert np.array_equal(column[name, "t"][1:], times[:-1] + 1 / 200)
    assert len(np.unique(column["ImuSensor", "dtheta[3]"])) > 1
    assert np.ptp(column["Trajectory", "theta_b[3]"]) > 0 and np.ptp(column["ImuSensor", "temperature_true"]) > 0
    assert np.array_equal(table.view(np.int64), reference.view(np.int64)), first_difference(table, reference)
    # and the comparison would see a seed lost on the way: another seed, other samples
    seed = vr(fmus, "ImuSensor", "seed")
    kind, value = parameters["ImuSensor"][seed]
    other = {**parameters, "ImuSensor": {**parameters["ImuSensor"], seed: (kind, value + 1)}}
    assert not np.array_equal(run_fmpy(fmus, other)[:, 1:], reference[:, 1:])


def test_c_host_reports_a_failing_fmu_with_its_log(host, case, tmp_path):
    fmus, parameters = case
    environment = host_environment()
    if environment.problems:
        pytest.skip(f"this Python cannot serve a non-Python host: {'; '.join(environment.problems)}")
    bad = {"ImuSensor": {vr(fmus, "ImuSensor", "failure_axis"): ("Integer", 7)}}
    done = run_host(host, tmp_path, setup_text(fmus, parameters, environment.libpython, bad),
                    environment.variables())
    assert done.returncode == 1, f"host.c exited {done.returncode}:\n{done.stderr[-3000:]}"
    assert "ImuSensor.failure_axis = 7: give one of 0, 1, 2, 3" in done.stderr  # the FMU's message, through host.c's logger
    # the failing call's own status (pythonfmu 0.7 gives a Python slave's failure as fmi2Fatal)
    assert "log ImuSensor [fmi2Error, logStatusError]: ImuSensor: fmi2ExitInitializationMode" in done.stderr
    assert "host: ImuSensor: fmi2ExitInitializationMode at t = 0 returned fmi2Fatal" in done.stderr
    assert done.stdout == ""
