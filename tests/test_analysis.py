"""Analysis and report: errors of a navigation that differs from the truth by known
offsets (position, velocity, attitude, rate, velocity increment) are those offsets;
segments, requirement verdicts; the report's files."""
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from insfmu.cli import main
from insfmu.study import analysis
from trajectory_fmu.trajectory import TrajectoryBlock

ATTITUDE_OFFSET_B = np.array([0.004, -0.002, 0.001])  # rotation from true to navigation body axes [rad]
DV_OFFSET_I = np.array([0.003, 0.0, -0.004])   # injected velocity-increment error, |.| = 0.005 m/s
DV_SPIKE_I = np.array([0.0, 0.012, 0.0])       # added at DV_SPIKE_T only, |offset + spike| = 0.013 m/s
DV_SPIKE_T = 200.0
PHI_OFFSET_B = np.array([2e-5, 0.0, -3e-5])    # injected attitude-increment error [rad], every row after the first


def _truth(stop=400.0, h=2.0):
    block = TrajectoryBlock({}, 1)
    rows = [{k: v[0].copy() for k, v in block.outputs_at_start(0.0).items()}]
    for k in range(int(stop / h)):
        rows.append({key: v[0].copy() for key, v in block.step(k * h, h).items()})
    time = np.arange(len(rows)) * h
    truth = {key: np.array([r[key] for r in rows]) for key in rows[0]}
    # the true velocity change over the last step, from its definition (not the block's own output)
    truth["dv_i"] = np.vstack([np.zeros((1, 3)), np.diff(truth["v_i"], axis=0)])
    # and the body's turn over it, q_bi(t) = q(−φ) ⊗ q_bi(t − h), by scipy's rotations
    turn = Rotation.from_quat(truth["q_bi"][1:], scalar_first=True) * Rotation.from_quat(
        truth["q_bi"][:-1], scalar_first=True).inv()
    truth["phi_b"] = np.vstack([np.zeros((1, 3)), -turn.as_rotvec()])
    return time, truth


def _table(time, truth, nav, extra=None):
    columns, data = ["time"], [time]
    for component, values in (("Trajectory", truth), ("Strapdown", nav)):
        for name in ("r_i", "v_i", "q_bi", "omega_ib_b", "dv_i", "phi_b"):
            for k in range(values[name].shape[1]):
                columns.append(f"{component}.{name}[{k + 1}]")
                data.append(values[name][:, k])
    for name, values in (extra or {}).items():
        columns.append(name)
        data.append(values)
    return columns, np.column_stack(data)


@pytest.fixture(scope="module")
def offset_run():
    """A 'navigation' = truth + 10 m along-track, 0.2 m/s radial, a fixed body rotation, a
    velocity-increment error DV_OFFSET_I on every row (DV_OFFSET_I + DV_SPIKE_I at DV_SPIKE_T)."""
    time, truth = _truth()
    rsw = analysis.rsw_frame(truth["r_i"], truth["v_i"])
    nav = dict(truth)
    nav["r_i"] = truth["r_i"] + 10.0 * rsw[:, 1]
    nav["v_i"] = truth["v_i"] + 0.2 * rsw[:, 0]
    C_hat_b = Rotation.from_rotvec(ATTITUDE_OFFSET_B)  # navigation body from true body
    nav["q_bi"] = (C_hat_b * Rotation.from_quat(truth["q_bi"], scalar_first=True)).as_quat(scalar_first=True)
    nav["omega_ib_b"] = truth["omega_ib_b"] + np.array([0.0, 0.0, 0.001])
    nav["dv_i"] = truth["dv_i"] + DV_OFFSET_I + np.where((time == DV_SPIKE_T)[:, None], DV_SPIKE_I, 0.0)
    nav["phi_b"] = truth["phi_b"] + np.where((time > 0)[:, None], PHI_OFFSET_B, 0.0)
    fixes = (time >= 36).astype(float)
    return time, _table(time, truth, nav, {"Strapdown.fixes_used": fixes})


def test_known_offsets_are_found(offset_run):
    _, (columns, table) = offset_run
    e = analysis.errors(columns, table)
    assert np.allclose(np.linalg.norm(e.position_i, axis=1), 10.0, rtol=0, atol=1e-6)
    assert np.allclose(e.position_rsw, [0.0, 10.0, 0.0], rtol=0, atol=1e-6)
    assert np.allclose(e.velocity_rsw, [0.2, 0.0, 0.0], rtol=0, atol=1e-9)
    assert np.allclose(e.attitude_b, ATTITUDE_OFFSET_B, rtol=0, atol=1e-12)
    assert np.allclose(e.rate_b, [0.0, 0.0, 0.001], rtol=0, atol=1e-15)
    spike = e.time == DV_SPIKE_T
    assert spike.sum() == 1
    assert np.allclose(e.velocity_increment_i[~spike], [0.003, 0.0, -0.004], rtol=0, atol=1e-9)
    assert np.allclose(e.velocity_increment_i[spike], [0.003, 0.012, -0.004], rtol=0, atol=1e-9)


def test_velocity_increment_error_maxima_per_segment(offset_run):
    _, (columns, table) = offset_run
    maxima = analysis.segment_maxima(analysis.errors(columns, table), analysis.segments(columns, table))
    assert maxima["release to first fix"]["velocity_increment"] == pytest.approx(0.005, abs=1e-9)   # 0–36 s
    assert maxima["whole run"]["velocity_increment"] == pytest.approx(0.013, abs=1e-9)              # the spike
    assert maxima["390–3345 s"]["velocity_increment"] == pytest.approx(0.005, abs=1e-9)


def test_a_stale_increment_is_found():
    """A navigation whose velocity is right but whose dv_i covers the last two steps from
    row 2 on (an increment accumulator never reset): δΔv_i = the truth's previous increment
    v_i(t − h) − v_i(t − 2h), computed here from v_i."""
    time, truth = _truth(stop=40.0, h=2.0)
    nav = dict(truth)
    nav["dv_i"] = np.vstack([truth["dv_i"][:2], truth["v_i"][2:] - truth["v_i"][:-2]])   # stale from row 2 on
    e = analysis.errors(*_table(time, truth, nav))
    expected = np.vstack([np.zeros((2, 3)), truth["v_i"][1:-1] - truth["v_i"][:-2]])
    assert np.linalg.norm(expected[2:], axis=1).min() > 1.0    # free fall: about g·h per step
    assert np.allclose(e.velocity_increment_i, expected, rtol=0, atol=1e-9)


def test_navigation_errors_on_any_leading_shape(offset_run):
    """N runs at one instant, (N, 3) / (N, 4), and (2, T/2, ·) give the known offsets with
    the inputs' leading shape."""
    time, truth = _truth()
    rsw = analysis.rsw_frame(truth["r_i"], truth["v_i"])
    assert rsw.shape == (len(time), 3, 3)
    nav = {"r_i": truth["r_i"] + 10.0 * rsw[:, 1], "v_i": truth["v_i"] + 0.2 * rsw[:, 0],
           "q_bi": (Rotation.from_rotvec(ATTITUDE_OFFSET_B) * Rotation.from_quat(truth["q_bi"], scalar_first=True)
                    ).as_quat(scalar_first=True),
           "omega_ib_b": truth["omega_ib_b"] + [0.0, 0.0, 0.001], "dv_i": truth["dv_i"] + DV_OFFSET_I,
           "phi_b": truth["phi_b"] + PHI_OFFSET_B}
    keys = ("r_i", "v_i", "q_bi", "omega_ib_b", "dv_i", "phi_b")
    n = 2 * (len(time) // 2)
    for lead, pick in (((7,), slice(0, 7)), ((2, n // 2), slice(0, n)), ((), 5)):
        t = {k: truth[k][pick].reshape(*lead, -1) for k in keys}
        m = {k: nav[k][pick].reshape(*lead, -1) for k in keys}
        e = analysis.navigation_errors(t, m)
        for name in ("position_i", "velocity_i", "position_rsw", "velocity_rsw", "attitude_b", "rate_b",
                     "velocity_increment_i", "attitude_increment_b"):
            assert getattr(e, name).shape == (*lead, 3), name
        assert np.allclose(e.position_rsw, [0.0, 10.0, 0.0], rtol=0, atol=1e-6)
        assert np.allclose(e.velocity_rsw, [0.2, 0.0, 0.0], rtol=0, atol=1e-9)
        assert np.allclose(e.attitude_b, ATTITUDE_OFFSET_B, rtol=0, atol=1e-12)
        assert np.allclose(e.rate_b, [0.0, 0.0, 0.001], rtol=0, atol=1e-15)
        assert np.allclose(e.velocity_increment_i, DV_OFFSET_I, rtol=0, atol=1e-9)
        assert np.allclose(e.attitude_increment_b, PHI_OFFSET_B, rtol=0, atol=1e-15)


def test_missing_velocity_increment_is_named(offset_run):
    _, (columns, table) = offset_run
    keep = [k for k, c in enumerate(columns) if not c.startswith("Trajectory.dv_i")]
    with pytest.raises(KeyError, match=r"no column Trajectory\.dv_i\[1\]"):
        analysis.errors([columns[k] for k in keep], table[:, keep])
    arrays = {"r_i": np.ones(3), "v_i": np.ones(3), "q_bi": np.array([1.0, 0, 0, 0]), "omega_ib_b": np.zeros(3),
              "phi_b": np.zeros(3)}
    with pytest.raises(KeyError, match="navigation has no 'dv_i'"):
        analysis.navigation_errors({**arrays, "dv_i": np.zeros(3)}, arrays)
    with pytest.raises(ValueError, match=r"truth 'q_bi' has shape \(3,\)"):
        analysis.navigation_errors({**arrays, "dv_i": np.zeros(3), "q_bi": np.ones(3)}, {**arrays, "dv_i": np.zeros(3)})


def test_segments_and_requirement_verdicts(offset_run):
    time, (columns, table) = offset_run
    spans = analysis.segments(columns, table)
    assert spans["release to first fix"] == (0.0, 36.0)
    assert spans["390–3345 s"] == (390.0, 400.0) and "release to first velocity update" not in spans
    maxima = analysis.segment_maxima(analysis.errors(columns, table), spans)
    assert maxima["whole run"]["roll"] == pytest.approx(0.004, abs=1e-12)
    isa = {"gyro_bias_deg_h": 0.0112, "gyro_bias_deg_h_uncertainty": 0.045, "gyro_bias_deg_h_corrected": True,
           "accel_bias_ug": 350.0, "accel_bias_ug_uncertainty": 173.0, "accel_bias_ug_corrected": False,
           "gyro_lsb_rad": math.pi * 2 ** -15, "accel_lsb_m_s": 0.1}
    rows = {r.name: r for r in analysis.requirements(analysis.errors(columns, table), isa)}
    assert rows["attitude roll"].value == pytest.approx(0.004 * 180 / math.pi) and rows["attitude roll"].passed
    assert rows["attitude rate yaw"].value == pytest.approx(0.001 * 180 / math.pi)
    assert rows["gyro drift"].value == 0.045 and rows["gyro drift"].passed            # corrected: the uncertainty
    assert rows["accelerometer bias"].value == pytest.approx(0.523) and rows["accelerometer bias"].passed  # not corrected
    # the speed increment: the actual per-interval error in the true sensor axes (scipy's rotation of
    # DV_OFFSET_I + DV_SPIKE_I at the spike's row), passes below 0.04572 m/s
    e = analysis.errors(columns, table)
    spike = int(np.flatnonzero(e.time == DV_SPIKE_T)[0])
    q = table[spike, [columns.index(f"Trajectory.q_bi[{k}]") for k in (1, 2, 3, 4)]]
    in_sensor_axes = Rotation.from_quat(q, scalar_first=True).apply(DV_OFFSET_I + DV_SPIKE_I)   # C_bi δΔv_i
    speed = rows["speed increment (per interval, sensor axes)"]
    assert speed.value == pytest.approx(np.abs(in_sensor_axes).max(), rel=1e-9) and speed.passed
    turn = rows["attitude increment (per interval, sensor axes)"]
    assert turn.value == pytest.approx(3e-5, rel=1e-9) and turn.passed       # max |PHI_OFFSET_B|, below π·2⁻¹⁵ rad
    assert np.allclose(e.attitude_increment_b[1:], PHI_OFFSET_B, rtol=0, atol=1e-15)
    assert rows["gyro scale factor"].value == 0.0


def test_report_writes_its_files_from_a_run_folder(offset_run, tmp_path, capsys):
    _, (columns, table) = offset_run
    np.savetxt(tmp_path / "result.csv", table, fmt="%.17g", delimiter=",", header=",".join(columns), comments="")
    summary = {"scenario": "offsets", "origin": None, "seed": 1, "start_time": 0.0, "stop_time": 400.0,
               "base_step": 2.0, "algorithm": "gauss-seidel", "wall_time_s": 0.0,
               "components": {"Trajectory": {"fmu": "Trajectory.fmu", "step_size": 2.0, "do_step_calls": 200,
                                             "parameters": {}}}}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    assert main(["report", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "attitude roll" in out and "release to first fix" in out and "max |δΔv| m/s" in out
    page = (tmp_path / "report.html").read_text()
    assert page.count('src="data:image/png;base64,') == 5 and page.count("<table>") == 3
    assert "max |δΔv| [m/s]" in page
    for name in ("errors_position.png", "errors_velocity.png", "errors_attitude.png", "errors_rate.png",
                 "errors_velocity_increment.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    figures = json.loads((tmp_path / "report.json").read_text())
    assert figures["final"]["position"] == pytest.approx(10.0, abs=1e-6)
    assert figures["segments"]["whole run"]["velocity_increment"] == pytest.approx(0.013, abs=1e-9)
    assert json.loads((tmp_path / "summary.json").read_text())["report"] == figures


def test_report_of_a_folder_without_a_run_says_so(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no result.csv; run the scenario first" in capsys.readouterr().err


def test_a_lagging_navigation_is_compared_with_the_truth_of_its_epoch():
    """A navigation that holds, in each row, the true state of 4 rows back (a Jacobi
    chain's lag) has zero errors at its epochs; rows whose epoch has no row are left out."""
    time, truth = _truth(stop=40.0, h=2.0)
    lagging = {name: np.roll(values, 4, axis=0) for name, values in truth.items()}
    epochs = np.concatenate([np.zeros(4), time[:-4]])
    columns, table = _table(time, truth, lagging, {"Strapdown.t": epochs})
    e = analysis.errors(columns, table)
    assert np.array_equal(e.time, epochs)
    for name in ("position_i", "velocity_i", "attitude_b", "rate_b", "velocity_increment_i"):
        assert np.abs(getattr(e, name)[4:]).max() == 0.0, name
    # compared row by row instead, the same navigation is off by 4 rows of motion
    table[:, columns.index("Strapdown.t")] = time
    assert np.linalg.norm(analysis.errors(columns, table).position_i[4:], axis=1).min() > 1000.0



def test_a_table_with_nan_gives_no_error_and_names_the_first_bad_value(offset_run):
    _, (columns, table) = offset_run
    bad = table.copy()
    bad[50, columns.index("Strapdown.v_i[2]")] = np.nan
    bad[60, columns.index("Trajectory.r_i[1]")] = np.inf
    with pytest.raises(analysis.NonFiniteError, match=r"^Trajectory.r_i\[1\] = inf at t = 120 s: no error, figure "
                                                      r"or requirement is computed from a value that is not finite"):
        analysis.errors(columns, bad)
    bad[60, columns.index("Trajectory.r_i[1]")] = 0.0
    with pytest.raises(analysis.NonFiniteError, match=r"^Strapdown.v_i\[2\] = nan at t = 100 s"):
        analysis.errors(columns, bad)


def test_a_requirement_is_never_judged_on_nan():
    with pytest.raises(analysis.NonFiniteError, match="requirement 'attitude roll': its value nan is not finite"):
        analysis.requirements_of_maxima(np.array([np.nan, 0.0, 0.0]), None, None)
    assert [r.passed for r in analysis.requirements_of_maxima(np.zeros(3), np.zeros(3), None)][:6] == [True] * 6


def test_report_of_a_run_with_nan_is_refused(offset_run, tmp_path, capsys):
    _, (columns, table) = offset_run
    bad = table.copy()
    bad[3:, columns.index("Strapdown.q_bi[1]")] = np.nan
    np.savetxt(tmp_path / "result.csv", bad, fmt="%.17g", delimiter=",", header=",".join(columns), comments="")
    (tmp_path / "summary.json").write_text(json.dumps({"components": {}}))
    assert main(["report", str(tmp_path)]) == 2
    assert "cannot report: Strapdown.q_bi[1] = nan at t = 6 s: no error, figure or requirement" \
        in capsys.readouterr().err
    assert not (tmp_path / "report.json").exists() and not (tmp_path / "report.html").exists()
