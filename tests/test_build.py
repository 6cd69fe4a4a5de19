"""FMU build: every slave becomes an FMU that fmpy validates, reproducibly, with unique script names."""
import math
import shutil
import subprocess
import sys

import pytest
from conftest import SLAVES
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from insfmu.fmi.build import FAMILIES, ROOT, BuildError, build_all, find_slaves


def _interface(path):
    model = read_model_description(str(path))
    return [(v.name, v.valueReference, v.causality, v.variability, v.type, v.initial, str(v.start))
            for v in model.modelVariables]


def test_test_fmus_pass_fmpy_validation(test_fmus):
    fmus = sorted(test_fmus.glob("*.fmu"))
    assert [f.stem for f in fmus] == ["Counter", "Faulty", "Gain", "Integrator", "Signal"]
    for fmu in fmus:
        assert validate_fmu(str(fmu)) == [], fmu.name


def test_build_is_reproducible(test_fmus, tmp_path):
    again = build_all(tmp_path, [SLAVES])
    for fmu in again:
        assert _interface(fmu) == _interface(test_fmus / fmu.name), fmu.name
        assert read_model_description(str(fmu)).guid == read_model_description(str(test_fmus / fmu.name)).guid
    guids = {read_model_description(str(fmu)).guid for fmu in again}
    assert len(guids) == len(again)  # the interface decides the GUID: different FMUs differ


def test_fmu_bundles_project_code(test_fmus):
    import zipfile
    names = zipfile.ZipFile(test_fmus / "Gain.fmu").namelist()
    assert "resources/insfmu/fmi/slave.py" in names
    assert "resources/gain_slave.py" in names
    assert not any("__pycache__" in n for n in names)


def test_product_fmus_pass_fmpy_validation(tmp_path):
    slaves = find_slaves([ROOT / f for f in FAMILIES])
    if not slaves:
        pytest.skip("no product slave in the FMU folders yet")
    for fmu in build_all(tmp_path):
        assert validate_fmu(str(fmu)) == [], fmu.name


def test_product_fmus_describe_every_variable_and_give_every_real_a_declared_unit(product_fmus):
    """Every variable has a description; every Real a unit defined in UnitDefinitions that
    its description names in brackets; the SI units have a BaseUnit (issue 14, item 6)."""
    fmus = sorted(product_fmus.glob("*.fmu"))
    assert [f.stem for f in fmus] == ["Gnss", "GnssLog", "ImuLog", "ImuSensor", "Mount", "SensorCorrection", "Strapdown",
                                      "StrapdownEkf", "Trajectory"]
    for fmu in fmus:
        model = read_model_description(str(fmu))
        defined = {unit.name: unit for unit in model.unitDefinitions}
        assert [v.name for v in model.modelVariables if not v.description] == [], fmu.name
        reals = [v for v in model.modelVariables if v.type == "Real"]
        assert [v.name for v in reals if v.unit not in defined] == [], fmu.name
        assert [v.name for v in reals if f"[{v.unit}]" not in v.description] == [], fmu.name
        assert set(defined) == {v.unit for v in reals}, fmu.name
        for name in ("m", "m/s2", "rad/s", "s", "deg/h", "ppm", "ug", "degC"):
            if name in defined:
                assert defined[name].baseUnit is not None, (fmu.name, name)
    imu = {u.name: u.baseUnit for u in read_model_description(str(product_fmus / "ImuSensor.fmu")).unitDefinitions}
    assert (imu["m/s2"].m, imu["m/s2"].s, imu["m/s2"].factor) == (1, -2, 1.0)
    assert (imu["deg/h"].rad, imu["deg/h"].s, imu["deg/h"].factor) == (1, -1, math.pi / 180 / 3600)
    assert (imu["ug"].m, imu["ug"].s, imu["ug"].factor) == (1, -2, 1e-6 * 9.80665)
    assert (imu["degC"].K, imu["degC"].offset) == (1, 273.15)
    assert (imu["ppm"].factor, imu["deg/h/degC2"].K) == (1e-6, -2)


def test_shared_script_names_are_refused(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        shutil.copy(SLAVES / "gain_slave.py", tmp_path / folder / "gain_slave.py")
    with pytest.raises(BuildError, match="share the script name 'gain_slave.py'"):
        find_slaves([tmp_path / "a", tmp_path / "b"])


SELF_CONTAINED = """
import sys
sys.meta_path = [f for f in sys.meta_path if "editable" not in type(f).__name__.lower()
                 and "editable" not in getattr(f, "__name__", "").lower()]
sys.path = [p for p in sys.path if p not in ("", {root!r})]
import fmpy
fmpy.simulate_fmu({fmu!r}, stop_time=0.005, step_size=0.005, output_interval=0.005, start_values={start!r})
import insfmu
print(insfmu.__file__, flush=True)
import os
os._exit(0)  # pythonfmu's library may corrupt the heap at finalisation (README, Known limits)
"""


#: the log players' logs for one step (they have no default log)
LOGS = {"ImuLog": "time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0,0,0,0,0,0,0\n0.005,1e-6,0,0,0,0,0.05\n",
        "GnssLog": "time,x,y,z,vx,vy,vz\n0,6378137,0,0,0,465,0\n"}


def test_product_fmus_run_without_the_repository(product_fmus, tmp_path):
    """Each FMU imports the project code it bundles, not the repository's: run one step
    with fmpy alone in a process that cannot see the repository."""
    fmus = sorted(product_fmus.glob("*.fmu"))
    assert fmus
    for fmu in fmus:
        start = {}
        if fmu.stem in LOGS:
            (tmp_path / f"{fmu.stem}.csv").write_text(LOGS[fmu.stem])
            start = {"log_file": str(tmp_path / f"{fmu.stem}.csv")}
        script = SELF_CONTAINED.format(root=str(ROOT), fmu=str(fmu), start=start)
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                              cwd=tmp_path)
        assert done.returncode == 0, f"{fmu.name}: {done.stderr[-1500:]}"
        assert str(ROOT) not in done.stdout and "resources" in done.stdout, (fmu.name, done.stdout)
