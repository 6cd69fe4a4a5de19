"""IMU and GNSS log playback (issue 19, item 4): our chain's ImuSensor and Gnss outputs
logged, played by the ImuLog and GnssLog FMUs into SensorCorrection and Strapdown, give
the chain's navigation bit for bit, through the FMUs and on the batch engine; logs of
rates in degrees read as the same increments; bad logs are refused with file and line."""
from __future__ import annotations

import dataclasses
import importlib.util
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from gnss_fmu.gnss_log import GnssLogBlock
from gnss_fmu.ports import GnssLogPorts
from imu_fmu.imu_log import ImuLogBlock
from imu_fmu.ports import ImuLogPorts
from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.batch import LaneRecorder, run_lanes
from insfmu.cosim.master import run
from insfmu.fmi.data_file import DataFileError
from insfmu.fmi.ports import PortArrays

ROOT = Path(__file__).resolve().parent.parent
FOLDER = ROOT / "scenarios" / "replay-log"
#: past the first fixes (35 s) with the default GNSS
STOP = Fraction(40)


def generator():
    spec = importlib.util.spec_from_file_location("replay_log_generate", FOLDER / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def round_trip(tmp_path_factory):
    """The chain recorded over 0–40 s, its logs written, and the replay scenario on them."""
    make = generator()
    columns, values, default = make.record(STOP)
    dest = tmp_path_factory.mktemp("replay_log")
    imu, gnss = make.write_logs(columns, values, dest)
    replay = dataclasses.replace(make.scenario(default, dest, imu, gnss), output_interval=default.output_interval)
    return columns, values, replay


def test_the_logged_chain_navigates_again_bit_for_bit(round_trip):
    columns, values, replay = round_trip
    result = run(replay)
    nav = [c for c in result.columns if c.startswith("Strapdown.")]
    assert len(nav) > 20 and {"Strapdown.r_i[1]", "Strapdown.q_bi[1]"} <= set(nav)
    assert len(result.time) == len(values)
    chain = values[:, [columns.index(c) for c in nav]]
    again = result.values[:, [result.columns.index(c) for c in nav]]
    differ = [c for j, c in enumerate(nav) if not np.array_equal(chain[:, j], again[:, j])]
    assert differ == []
    # the GNSS log held valid fixes by the end (the default's first valid fix is at 35 s)
    assert values[-1, columns.index("Gnss.fix_valid")] == 1 and values[-1, columns.index("Gnss.fix_count")] >= 35


def test_the_batch_engine_plays_the_logs_as_the_fmus_do(round_trip):
    _, _, replay = round_trip
    result = run(replay)
    recorder = LaneRecorder(replay, [0])
    timings = run_lanes(replay, [replay.seed], [recorder])
    lane = recorder.result(0, timings)
    assert lane.columns == result.columns and np.array_equal(lane.values, result.values)


def test_the_committed_scenario_runs_where_it_is(capsys):
    assert main(["validate", str(FOLDER)]) == 0
    assert "warning" not in capsys.readouterr().err


def _imu_outputs():
    return PortArrays(ImuLogPorts.outputs, 2).views


def test_a_log_of_rates_in_degrees_gives_the_increments(tmp_path):
    """ω in deg/s and f over each interval: Δθ = ω·π/180·Δt, Δv = f·Δt, for any rate,
    also irregular, on both runs."""
    t = np.array([0.0, 0.01, 0.025, 0.03])
    omega_deg, f = np.array([[1.0, -2.0, 3.0]]) * (1 + t[:, None]), np.array([[0.5, 9.81, -1.0]]) * (2 - t[:, None])
    path = tmp_path / "rates.csv"
    path.write_text("time,omega_x,omega_y,omega_z,f_x,f_y,f_z\n" +
                    "".join(",".join(repr(float(x)) for x in (t[k], *omega_deg[k], *f[k])) + "\n" for k in range(4)))
    out = _imu_outputs()
    block = ImuLogBlock(path, "deg", 21.5, out)
    block.start(0.0)
    for k in (1, 2, 3):
        block.step(t[k - 1], t[k] - t[k - 1])
        dt = t[k] - t[k - 1]
        assert np.allclose(out["dtheta"], omega_deg[k] * math.pi / 180 * dt, rtol=1e-15, atol=0)
        assert np.allclose(out["dv"], f[k] * dt, rtol=1e-15, atol=0)
        assert np.all(out["t"] == t[k]) and np.all(out["valid"]) and np.all(out["temperature_measured"] == 21.5)


def test_a_log_starting_after_the_start_time_outputs_no_sample_until_it_starts(tmp_path):
    path = tmp_path / "late.csv"
    path.write_text("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.01,1,2,3,4,5,6\n0.02,1,2,3,4,5,6\n")
    out = _imu_outputs()
    ImuLogBlock(path, "rad", 20.0, out).start(0.0)
    assert not out["valid"].any() and np.all(out["dtheta"] == 0) and np.all(out["t"] == 0.0)


@pytest.mark.parametrize("text, expected", [
    ("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y\n0,0,0,0,0,0\n", "none whole of the groups"),
    ("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z,omega_x,omega_y,omega_z,f_x,f_y,f_z\n" + "0," * 12 + "0\n",
     "more than one of the groups"),
    ("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z,speed\n0,0,0,0,0,0,0,1\n", "unknown column 'speed'"),
    ("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0,0,0,0,0,0,0\n0,0,0,0,0,0,0\n", "line 3, column 'time'"),
    ("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0,0,0,0,0,x,0\n", "line 2, column 'dv_y': 'x'"),
    ("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z,valid\n0,0,0,0,0,0,0,2\n", "line 2, column 'valid'"),
])
def test_a_bad_imu_log_is_refused_with_file_line_and_column(tmp_path, text, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises((DataFileError, ValueError), match="bad.csv") as caught:
        ImuLogBlock(path, "rad", 20.0, _imu_outputs())
    assert expected in str(caught.value)


def test_a_step_end_without_a_row_names_the_time_and_the_rows_near_it(tmp_path):
    path = tmp_path / "sparse.csv"
    path.write_text("time,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n")
    block = ImuLogBlock(path, "rad", 20.0, _imu_outputs())
    block.start(0.0)
    with pytest.raises(ValueError, match=r"no row at the step end t = 0.005 s .* 0.0 and 0.01 s"):
        block.step(0.0, 0.005)


def test_gnss_fixes_are_released_at_their_arrival_and_an_invalid_one_keeps_the_last_values(tmp_path):
    path = tmp_path / "fixes.csv"
    path.write_text("time,x,y,z,vx,vy,vz,valid,sigma_r\n1,10,0,0,1,0,0,1,2.5\n2,20,0,0,2,0,0,0,2.5\n3,30,0,0,3,0,0,1,2.5\n")
    out = PortArrays(GnssLogPorts.outputs, 1).views
    block = GnssLogBlock(path, 0.25, out)
    block.start(0.0)
    assert out["fix_count"][0] == 0
    block.step(1.0, 0.2)            # to 1.2 s: the fix of 1 s arrives at 1.25 s
    assert out["fix_count"][0] == 0
    block.step(1.2, 0.1)            # to 1.3 s
    assert out["fix_count"][0] == 1 and out["fix_t"][0] == 1.0 and out["fix_arrival_t"][0] == 1.25
    assert out["fix_r_i"][0, 0] == 10.0 and out["fix_valid"][0]
    block.step(1.3, 1.0)            # to 2.3 s: the invalid fix of 2 s
    assert out["fix_count"][0] == 2 and not out["fix_valid"][0] and out["fix_r_i"][0, 0] == 10.0
    block.step(2.3, 2.0)            # to 4.3 s
    assert out["fix_count"][0] == 3 and out["fix_r_i"][0, 0] == 30.0 and out["fix_v_i"][0, 0] == 3.0


def test_a_gnss_log_arriving_before_its_fix_is_refused(tmp_path):
    path = tmp_path / "early.csv"
    path.write_text("time,arrival,x,y,z,vx,vy,vz\n1,0.5,0,0,0,0,0,0\n")
    with pytest.raises(ValueError, match=r"early.csv, line 2, column 'arrival': 0.5 is before the fix's time 1.0"):
        GnssLogBlock(path, 0.0, PortArrays(GnssLogPorts.outputs, 1).views)
