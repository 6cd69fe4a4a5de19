"""FMU state and step size (issue 14, item 7): every FMU's fmi2GetFMUstate/fmi2SetFMUstate and
fmi2(De)SerializeFMUstate restore everything a later doStep depends on.

For each FMU, through fmpy's FMU2Slave and pythonfmu's library: run some steps with
realistic inputs (epochs at the step's end), save the state, record k more steps, restore
and run the same k steps again: the outputs are bit-identical. The windows are chosen so
that the hidden state turns over in them: the Trajectory integrates its next table of
steps, the ImuSensor takes its next draws in hand (and its streams their next chunk), the
Gnss draws and releases fixes, the Strapdown applies fixes and a velocity update. A
serialised state restores a fresh instance, in this process and in another. Then the
FMUs that declare canHandleVariableCommunicationStepSize give, with varying steps, what
fixed steps give.
"""
from __future__ import annotations

import math
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from imu_fmu.imu_sensor import IN_HAND
from insfmu.cosim import master
from insfmu.fmi import state as fmu_state
from insfmu.fmi.ports import PortArrays
from trajectory_fmu.trajectory import C_M, TrajectoryBlock

STOP = 200.0   # above the Strapdown's t_velocity_update default (137 s)
H = 0.005
R0, V0 = np.array([6390140.0, 0.0, 0.0]), np.array([147.0, 147.0, 0.0])


def _vector(name, values):
    return {f"{name}[{k}]": float(x) for k, x in enumerate(values, start=1)}


def _sensor_inputs(t):
    w, f = np.array([0.1, -0.2, 0.3]), np.array([9.8, 0.5, -1.0])
    return {**_vector("theta_b", w * t), **_vector("nu_b", f * t), **_vector("omega_ib_b", w),
            **_vector("domega_ib_b", [0.0, 0.0, 0.0]), **_vector("f_b", f), "t_in": t}


def _mount_inputs(t):
    """A rate and a specific force that vary, with their exact integrals."""
    return {**_vector("omega_ib_b_in", [0.1 * math.sin(t), -0.2, 0.3 * math.cos(t)]),
            **_vector("theta_b_in", [0.1 * (1.0 - math.cos(t)), -0.2 * t, 0.3 * math.sin(t)]),
            **_vector("domega_ib_b_in", [0.1 * math.cos(t), 0.0, -0.3 * math.sin(t)]),
            **_vector("f_b_in", [9.8 + t, 0.5, -1.0]), **_vector("nu_b_in", [9.8 * t + 0.5 * t * t, 0.5 * t, -t]),
            "t_in": t}


def _correction_inputs(t):
    n = round(t / H)
    return {**_vector("dtheta_1", np.array([1e-4, -2e-4, 3e-4]) * (1.0 + 0.1 * math.sin(n))),
            **_vector("dv_1", np.array([0.05, 0.001, -0.01]) * (1.0 + 0.1 * math.cos(n))),
            "temperature_1": 24.0 + 1e-3 * n, "valid_1": True, "saturated_1": False, "t_in": t}


def _fix(t):
    """The GNSS fix released by t: epochs k s, latency 0.1 s."""
    count = math.floor(t - 0.1 + 1e-9) + 1 if t >= 0.1 - 1e-9 else 0
    epoch = float(max(count - 1, 0))
    return count, epoch


def _strapdown_inputs(t):
    n = round(t / H)
    count, epoch = _fix(t)
    return {**_vector("dtheta_b", np.array([1e-4, -2e-4, 3e-4]) * (1.0 + 0.1 * math.sin(n))),
            **_vector("dv_b", [0.05, 0.001, -0.01]), "t_imu": t,
            **_vector("fix_r_i", R0 + V0 * epoch + [3.0, -2.0, 1.0]), **_vector("fix_v_i", V0 + [0.1, 0.0, -0.1]),
            "fix_t": epoch, "fix_count": count, "fix_valid": True}


def _gnss_inputs(t):
    return {**_vector("r_i", R0 + V0 * t), **_vector("v_i", V0), "t": t}


def _trajectory_window(h):
    """(steps before the save, steps after) around the Trajectory's next table of steps."""
    block = TrajectoryBlock({}, 1)
    block.outputs_at_start(0.0)
    block.step(0.0, h)
    rows = int(block.clock[C_M])
    return rows - 50, 100


#: FMU → (parameters, inputs at an epoch, step, steps before the save, steps after)
CASES = {
    "Trajectory": ({}, lambda t: {}, 0.05, *_trajectory_window(0.05)),
    "Mount": ({"rigid": False, "vibration_sine_lines": "50 0.1 x 0 100", "vibration_psd": "10 0.001; 100 0.001",
               "vibration_psd_lines": 20, "seed": 3}, _mount_inputs, H, 100, 200),
    "ImuSensor": ({"gyro_arw_deg_rt_h": 0.3, "accel_bias_instability_ug": 30.0, "seed": 5}, _sensor_inputs, H,
                  IN_HAND - 56, 2 * IN_HAND),
    "SensorCorrection": ({}, _correction_inputs, H, 50, 100),
    "Strapdown": ({"t_velocity_update": 0.0, "velocity_update_fixes": 2}, _strapdown_inputs, H, 150, 300),
    "StrapdownEkf": ({"history_duration": 1.0}, _strapdown_inputs, H, 150, 300),
    "Gnss": ({"outages": "", "seed": 7}, _gnss_inputs, H, 150, 400),
}


def _moves(values):
    """The values change by more than rounding."""
    return np.ptp(values) > 1e-9 * np.max(np.abs(values))


class _Fmu:
    """One started instance of a product FMU with the master's log capture."""

    def __init__(self, fmus, name, parameters, inputs):
        path = fmus / f"{name}.fmu"
        self.model = read_model_description(str(path))
        self.instance = master._Instance(name, master._unzipped(path), self.model)
        master._instantiate(self.instance)
        self.fmu, self.inputs = self.instance.fmu, inputs
        self.variables = {v.name: v for v in self.model.modelVariables}
        self.outputs = {kind: [v.valueReference for v in self.model.modelVariables
                               if v.causality == "output" and v.type == kind] for kind in ("Real", "Integer", "Boolean")}
        self.fmu.setupExperiment(startTime=0.0, stopTime=STOP)
        self.fmu.enterInitializationMode()
        self.set({**parameters, **inputs(0.0)})
        self.fmu.exitInitializationMode()

    def set(self, values):
        for name, value in values.items():
            variable = self.variables[name]
            setter = getattr(self.fmu, f"set{variable.type}")
            setter([variable.valueReference], [value])

    def run(self, first, steps, h):
        """Steps first … first + steps − 1 of length h; the outputs after each."""
        return self.steps([(n * h, h) for n in range(first, first + steps)])

    def steps(self, steps):
        """doStep(t, h) for each (t, h) of ``steps``, inputs at t + h; the outputs after each."""
        rows = []
        for t, h in steps:
            self.set(self.inputs(t + h))
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            rows.append((self.fmu.getReal(self.outputs["Real"]), self.fmu.getInteger(self.outputs["Integer"]),
                         self.fmu.getBoolean(self.outputs["Boolean"])))
        return rows

    def errors(self):
        return [m for m in self.instance.messages if m.startswith(("[error]", "[fatal]"))]

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("name", CASES)
def test_a_restored_state_replays_the_steps_bit_for_bit(product_fmus, name):
    parameters, inputs, h, before, after = CASES[name]
    assert read_model_description(str(product_fmus / f"{name}.fmu")).coSimulation.canGetAndSetFMUstate
    fmu = _Fmu(product_fmus, name, parameters, inputs)
    try:
        fmu.run(0, before, h)
        state = fmu.fmu.getFMUstate()
        recorded = fmu.run(before, after, h)
        for attempt in (1, 2):   # the same state serves twice
            fmu.fmu.setFMUstate(state)
            assert fmu.run(before, after, h) == recorded, f"{name}: restore {attempt} differs"
        fmu.fmu.freeFMUstate(state)
        assert fmu.errors() == []
        assert _moves([row[0][0] for row in recorded]), f"{name}: the outputs do not move"
    finally:
        fmu.close()


@pytest.mark.parametrize("name", CASES)
def test_a_serialised_state_restores_a_fresh_instance(product_fmus, name):
    parameters, inputs, h, before, after = CASES[name]
    source = _Fmu(product_fmus, name, parameters, inputs)
    try:
        source.run(0, before, h)
        state = source.fmu.getFMUstate()
        data = source.fmu.serializeFMUstate(state)
        source.fmu.freeFMUstate(state)
        recorded = source.run(before, after, h)
        assert source.errors() == []
    finally:
        source.close()
    fresh = _Fmu(product_fmus, name, {}, inputs)   # default parameters: the state brings the source's
    try:
        state = fresh.fmu.deSerializeFMUstate(data)
        fresh.fmu.setFMUstate(state)
        fresh.fmu.freeFMUstate(state)
        assert fresh.run(before, after, h) == recorded
        for parameter, value in parameters.items():   # fmpy's getString gives bytes
            variable = fresh.variables[parameter]
            [got] = getattr(fresh.fmu, f"get{variable.type}")([variable.valueReference])
            assert (got.decode() if isinstance(got, bytes) else got) == value, parameter
        assert fresh.errors() == []
    finally:
        fresh.close()


RESTORE_ELSEWHERE = """
import os, pickle, sys
from pathlib import Path
sys.path.insert(0, {tests!r})
from test_fmu_state import CASES, _Fmu
folder = Path({folder!r})
for name, (parameters, inputs, h, before, after) in CASES.items():
    fmu = _Fmu(Path({fmus!r}), name, {{}}, inputs)
    state = fmu.fmu.deSerializeFMUstate((folder / f"{{name}}.state").read_bytes())
    fmu.fmu.setFMUstate(state)
    same = fmu.run(before, after, h) == pickle.loads((folder / f"{{name}}.rows").read_bytes())
    print(name, "same" if same and not fmu.errors() else f"differs {{fmu.errors()}}")
sys.stdout.flush()
os._exit(0)   # pythonfmu's static destructors (README, Known limits)
"""


def test_a_serialised_state_restores_an_instance_in_another_process(product_fmus, tmp_path):
    for name, (parameters, inputs, h, before, after) in CASES.items():
        fmu = _Fmu(product_fmus, name, parameters, inputs)
        try:
            fmu.run(0, before, h)
            state = fmu.fmu.getFMUstate()
            (tmp_path / f"{name}.state").write_bytes(fmu.fmu.serializeFMUstate(state))
            fmu.fmu.freeFMUstate(state)
            (tmp_path / f"{name}.rows").write_bytes(pickle.dumps(fmu.run(before, after, h)))
        finally:
            fmu.close()
    script = RESTORE_ELSEWHERE.format(tests=str(Path(__file__).parent), folder=str(tmp_path), fmus=str(product_fmus))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split("\n")[:-1] == [f"{name} same" for name in CASES], done.stdout


def test_a_state_of_another_model_is_refused_and_changes_nothing(product_fmus):
    trajectory = _Fmu(product_fmus, "Trajectory", {}, lambda t: {})
    gnss = _Fmu(product_fmus, "Gnss", {"outages": ""}, _gnss_inputs)
    try:
        trajectory.run(0, 3, H)
        state = trajectory.fmu.getFMUstate()
        data = trajectory.fmu.serializeFMUstate(state)
        trajectory.fmu.freeFMUstate(state)
        gnss.run(0, 10, H)
        own = gnss.fmu.getFMUstate()
        expected = gnss.run(10, 250, H)
        gnss.fmu.setFMUstate(own)
        foreign = gnss.fmu.deSerializeFMUstate(data)
        with pytest.raises(FMICallException, match="fmi2SetFMUstate failed"):
            gnss.fmu.setFMUstate(foreign)   # fmi2Fatal: the failure status pythonfmu gives
        assert any("fmi2SetFMUstate" in m and "the state is one of 'Trajectory', not of 'Gnss'" in m for m in gnss.errors()), \
            gnss.errors()
        assert gnss.run(10, 250, H) == expected
        for state in (own, foreign):
            gnss.fmu.freeFMUstate(state)
    finally:
        trajectory.close()
        gnss.close()


def test_views_stay_views_of_the_restored_arrays():
    """A PortArrays' named views, a view of a view, a transposed and a reversed view: after
    the round trip each writes into the restored flat array, and the original is untouched."""
    from insfmu.fmi.ports import Port

    arrays = PortArrays({"a": Port(3), "b": Port(None), "n": Port(None, int)}, 2)
    graph = {"arrays": arrays, "inner": arrays.views["a"][:, 1:], "t": arrays.flat[float].T,
             "back": arrays.flat[float][::-1, ::-2]}
    restored = fmu_state.loads(fmu_state.dumps(graph))
    flat = restored["arrays"].flat[float]
    restored["arrays"].views["b"][1] = 5.0
    restored["inner"][0, 0] = 7.0
    restored["t"][0, 1] = 9.0
    restored["back"][0, 0] = 11.0
    assert flat.tolist() == [[0.0, 7.0, 0.0, 0.0], [9.0, 0.0, 0.0, 11.0]]
    assert restored["arrays"].views.flat is restored["arrays"].flat
    assert not arrays.flat[float].any()


def test_numba_kernels_survive_the_round_trip():
    from nav_fmu.strapdown import rotation_quaternion

    assert fmu_state.loads(fmu_state.dumps({"k": rotation_quaternion}))["k"] is rotation_quaternion


def test_a_view_of_a_non_contiguous_array_is_refused_by_name():
    base = np.ndarray((4,), float, buffer=bytearray(64), strides=(16,))   # no owner array of its memory
    with pytest.raises(fmu_state.StateError, match=r"a view \(3,\) of a non-contiguous array \(4,\)"):
        fmu_state.dumps(base[1:])


# -- canHandleVariableCommunicationStepSize -------------------------------------------
#: steps of 1/64 s, and steps of 1/128 to 1/16 s meeting them every 1/8 s (binary
#: fractions: the epochs of both are exact and equal there)
FIXED = [1 / 64] * 8
VARIABLE = [1 / 64, 1 / 128, 1 / 128, 1 / 32, 1 / 16]
#: FMU → (parameters, inputs at an epoch, seconds run, the Real outputs of the last step by definition)
VARIABLE_STEP = {
    "Trajectory": ({}, lambda t: {}, 2.0, ("dv_i", "phi_b")),
    "Mount": ({"rigid": False, "linear_natural_frequency_hz": 5.0, "angular_natural_frequency_hz": 3.0},
              lambda t: _steps_after_start(t), 1.0, ()),
    "Gnss": ({"outages": "", "seed": 7}, _gnss_inputs, 3.0, ()),
}


def _steps_after_start(t):
    """Mount inputs that step just after the start (the filter starts in steady state on
    those at t = 0): a held input, for which the mount's zero-order hold is exact whatever
    the steps, so that its step response is the same at every epoch."""
    w, f = ([0.1, -0.2, 0.3], [9.8, 0.5, -1.0]) if t == 0.0 else ([0.3, 0.1, -0.2], [12.0, -1.5, 2.0])
    return {**_vector("omega_ib_b_in", w), **_vector("theta_b_in", np.multiply(w, t)),
            **_vector("domega_ib_b_in", [0.0, 0.0, 0.0]), **_vector("f_b_in", f),
            **_vector("nu_b_in", np.multiply(f, t)), "t_in": t}


def _every_eighth(fmu, sizes, seconds):
    """The outputs at the epochs k/8 s of a run of ``sizes`` repeated for ``seconds``."""
    steps, t = [], 0.0
    while t < seconds:
        for h in sizes:
            steps.append((t, h))
            t += h
    rows = fmu.steps(steps)
    return {t + h: row for (t, h), row in zip(steps, rows) if (t + h) * 8 == round((t + h) * 8)}


def test_only_the_blocks_that_allow_it_declare_a_variable_step_size(product_fmus):
    """The ImuSensor samples at a fixed period; the SensorCorrection's angular
    acceleration and the Strapdown's coning and sculling compensation assume equal sample
    intervals: they do not declare it."""
    declared = {name for name in CASES if read_model_description(
        str(product_fmus / f"{name}.fmu")).coSimulation.canHandleVariableCommunicationStepSize}
    assert declared == set(VARIABLE_STEP)


@pytest.mark.parametrize("name", VARIABLE_STEP)
def test_a_variable_step_size_gives_the_fixed_step_results(product_fmus, name):
    """At the epochs both runs reach, steps of 1/128 to 1/16 s give what steps of 1/64 s
    give: the truth and its running integrals, the mount's filter (its integrals advance by
    the source's epochs), the fixes (tagged with the truth epochs, released after their
    latency); dv_i and phi_b, the Trajectory's velocity change and turn over the last step, differ."""
    parameters, inputs, seconds, of_the_step = VARIABLE_STEP[name]
    runs = []
    for sizes in (FIXED, VARIABLE):
        fmu = _Fmu(product_fmus, name, parameters, inputs)
        try:
            runs.append(_every_eighth(fmu, sizes, seconds))
            assert fmu.errors() == []
        finally:
            fmu.close()
    fixed, variable = runs
    assert sorted(fixed) == sorted(variable) and len(fixed) == 8 * seconds
    reals = [v.name.split("[")[0] not in of_the_step for v in read_model_description(
        str(product_fmus / f"{name}.fmu")).modelVariables if v.causality == "output" and v.type == "Real"]
    for t in fixed:
        np.testing.assert_allclose(np.compress(reals, variable[t][0]), np.compress(reals, fixed[t][0]),
                                   rtol=1e-12, atol=1e-12, err_msg=f"{name} at {t} s")
        assert variable[t][1:] == fixed[t][1:], f"{name} at {t} s"
    assert _moves([row[0][0] for row in fixed.values()]), f"{name}: the outputs do not move"
