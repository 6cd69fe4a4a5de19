"""insfmu.cosim.preflight: what `insfmu validate`, `run` and `batch` refuse with exit 2 before any
simulation — blocks that refuse their values, replay files, record patterns, FMUs without
binaries, runs too large for the machine."""
import dataclasses
import re
import zipfile
from fractions import Fraction
from pathlib import Path

import pytest
from conftest import component, scenario

from insfmu.cli import main
from insfmu.cosim import preflight, ssp

ROOT = Path(__file__).resolve().parent.parent
ALDEBARAN = ROOT / "scenarios" / "aldebaran"
HEADER = "time,x,y,z,vx,vy,vz"
#: a straight line at 7 km/s, 10 samples
GOOD = [HEADER] + [f"{t},{7e6 + 7000 * t},0,0,7000,0,0" for t in range(10)]


def replay_scenario(product_fmus, tmp_path, lines: list[str] | None) -> Path:
    """A Trajectory replaying ``flight.csv`` (``lines``; None: no such file), saved in ``tmp_path``."""
    data = tmp_path / "flight.csv"
    if lines is not None:
        data.write_text("\n".join(lines) + "\n")
    s = scenario([component(product_fmus, "Trajectory", "Trajectory", "0.1",
                            {"motion": "replay", "replay_file": str(data)})], stop="5")
    return ssp.save(s, tmp_path / "replay").parent


@pytest.mark.parametrize("lines, message", [
    (None, "cannot read the replay file"),
    (["time,x,y,z,vx,vy"] + [g.rsplit(",", 1)[0] for g in GOOD[1:]], r"header: missing column\(s\) vz"),
    (GOOD[:3] + ["2,7e6,nan,0,7000,0,0"] + GOOD[4:], r"line 4, column 'y': 'nan'; values must be finite"),
    (GOOD[:2] + [GOOD[3], GOOD[2]] + GOOD[4:], r"line 4, column 'time': 1.0 follows 2.0 \(line 3\); times must be "
                                               r"strictly increasing"),
])
@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_bad_replay_file_is_refused_before_the_run(product_fmus, tmp_path, capsys, lines, message, command):
    folder = replay_scenario(product_fmus, tmp_path, lines)
    out = ["--out", str(tmp_path / "out")] if command == "run" else []
    assert main([command, str(folder), *out]) == 2
    error = capsys.readouterr().err
    assert re.search(f"component 'Trajectory': the Trajectory block refuses its parameters: ReplayFileError: "
                     f"{re.escape(str(tmp_path / 'flight.csv'))}.*{message}", error), error
    assert not (tmp_path / "out").exists()


def test_a_good_replay_file_passes(product_fmus, tmp_path, capsys):
    assert main(["validate", str(replay_scenario(product_fmus, tmp_path, GOOD))]) == 0, capsys.readouterr().err


def test_replay_data_shorter_than_the_run_is_refused_and_data_up_to_the_stop_runs(product_fmus, tmp_path, capsys):
    """Data over 0–6.3 s: a 12 s run is refused before it starts (it failed at 6.3 s); a run
    to 6.3 s, whose last step ends at 6.2 + 0.1 = 6.300000000000001 s, past the data by a
    rounding error, runs to its end."""
    import math
    r, w = 7e6, 1e-3   # a circle (a straight line has no attitude of its velocity frame)
    turning = [HEADER] + [f"{0.7 * k:.1f},{r * math.cos(w * 0.7 * k)},{r * math.sin(w * 0.7 * k)},0,"
                          f"{-r * w * math.sin(w * 0.7 * k)},{r * w * math.cos(w * 0.7 * k)},0" for k in range(10)]
    folder = replay_scenario(product_fmus, tmp_path, turning)
    assert main(["validate", str(folder), "--stop-time", "12"]) == 2
    assert (f"the replay file {tmp_path / 'flight.csv'} covers [0.0, 6.3] s, the run [0.0, 12.0] s: give data over "
            f"the whole run or a stop time within it") in capsys.readouterr().err
    assert main(["run", str(folder), "--stop-time", "6.3", "--out", str(tmp_path / "out")]) == 0, \
        capsys.readouterr().err


@pytest.mark.parametrize("assignment, message", [
    ("Trajectory.t_stage1_end=1", "ValueError: Aldebaran phase times must satisfy t_stage1_start < t_stage1_end"),
    ("Gnss.latency=5", "ValueError: gnss parameter latency=5.0 s: valid latencies are 0 <= latency < fix_interval"),
    ("Trajectory.motion=replay", "ValueError: motion 'replay' needs the parameter replay_file"),
    ("ImuSensor.bias_instability_tau_max_s=0.5", "ValueError: sensor parameter bias_instability_tau_max_s=0.5 "
                                                 "must be >= bias_instability_tau_min_s=1.0"),
])
def test_values_the_block_refuses_together_are_refused_by_validate(assignment, message, capsys):
    assert main(["validate", str(ALDEBARAN), "--set", assignment]) == 2
    error = capsys.readouterr().err
    assert "SystemStructure.ssd:" in error and "block refuses its parameters: " + message in error, error


def test_a_record_pattern_matching_nothing_is_refused_by_validate(test_fmus, tmp_path, capsys):
    s = scenario([component(test_fmus, "src", "Signal", "0.5", outputs=("y",))], stop="1",
                 recorded=("src.y", "src.nothing"))
    folder = ssp.save(s, tmp_path / "s").parent
    assert main(["validate", str(folder)]) == 2
    assert "Record pattern 'src.nothing' matches no output; outputs are named Component.variable, e.g. src.y" \
        in capsys.readouterr().err


def test_an_fmu_without_a_binary_for_this_platform_is_refused(test_fmus, tmp_path, capsys):
    fmu = tmp_path / "fmus" / "Signal.fmu"
    fmu.parent.mkdir()
    fmu.write_bytes((test_fmus / "Signal.fmu").read_bytes())
    folder = ssp.save(scenario([component(fmu.parent, "src", "Signal", "0.5", outputs=("y",))], stop="1"),
                      tmp_path / "s").parent
    with zipfile.ZipFile(test_fmus / "Signal.fmu") as source, zipfile.ZipFile(fmu, "w") as target:
        for item in source.infolist():
            if not item.filename.startswith("binaries/linux64/"):
                target.writestr(item, source.read(item))
    assert main(["validate", str(folder)]) == 2
    assert "Signal.fmu has no binary for this platform (binaries/linux64/Signal.so); it holds " \
           "['binaries/win64/Signal.dll']" in capsys.readouterr().err


def test_a_stop_time_too_long_for_memory_is_refused(capsys):
    assert main(["validate", str(ALDEBARAN), "--stop-time", "1e9"]) == 2
    assert re.search(r"1e\+09 s would need about [\d.e+]+ GiB of memory; the limit is [\d.]+ GiB \(50% of this "
                     r"machine's\)", capsys.readouterr().err)


def test_a_run_count_too_large_is_refused_before_the_batch(tmp_path, capsys):
    assert main(["batch", str(ALDEBARAN), "--runs", "100000000", "--stop-time", "10",
                 "--out", str(tmp_path / "out")]) == 2
    assert "10 s × 100000000 runs would need about" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_batch_too_long_for_the_wall_time_limit_is_refused(test_fmus):
    """The batch's time: runs per worker × IMU samples × the cost of one; above a week, refused."""
    s = scenario([component(test_fmus, "src", "Signal", "0.5", outputs=("y",))], stop="1e6",
                 output_interval=Fraction(10**5))
    found = preflight.estimate(s, runs=1000, workers=2)
    assert found.seconds == pytest.approx(preflight.BATCH_SECONDS_PER_LANE_SAMPLE * 2_000_000 * 500)
    longer = dataclasses.replace(found, seconds=8 * 86400.0)
    with pytest.raises(ssp.SspError, match=r"1e\+06 s × 1000 runs would take about 8 days; the limit is 7 days"):
        longer.refuse_above_limits(s)
    found.refuse_above_limits(s)


def test_the_estimate_of_the_default_scenario_is_near_what_it_takes(capsys):
    """README: the whole mission takes 40-55 s here, about 100 MiB."""
    assert main(["validate", str(ALDEBARAN)]) == 0
    memory, seconds = map(float, re.search(r"estimated: (\d+) MiB of memory, (\d+) s of wall time",
                                           capsys.readouterr().out).groups())
    assert memory < 100 and 30 < seconds < 120
