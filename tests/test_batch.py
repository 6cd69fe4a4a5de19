"""The batch engine against the FMU path (issue 7): lane k of a batch and an FMU run with
the same run seed give the same numbers, bit for bit; the campaign's on-the-fly figures
agree with the report's figures of that FMU run; the lanes do not depend on how the runs
are grouped; bad input is a clear error.

The window is the default scenario's 0–40 s, with the velocity updates from 35 s on so
that every mission segment but 390–3345 s occurs in it (first GNSS fix at 35 s).
"""
import dataclasses
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import component, scenario

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.batch import BatchError, BatchFailure, LaneRecorder, run_lanes, run_seeds
from insfmu.cosim.master import run
from insfmu.cosim.results import write_run
from insfmu.numerics.random_streams import BUFFER, RandomStreams
from insfmu.study.campaign import ENVELOPE, ENVELOPE_PLOTS, FigureReducer, run_campaign
from insfmu.study.report import build

ALDEBARAN = Path(__file__).resolve().parent.parent / "scenarios" / "aldebaran"
STOP = Fraction(40)


def window(fmus: Path, stop=STOP):
    """The default scenario over 0–stop s, its FMUs taken from ``fmus``."""
    sc = ssp.load(ALDEBARAN).with_parameters({"Strapdown": {"t_velocity_update": 35.0}})
    return dataclasses.replace(sc, stop_time=stop, components=tuple(
        dataclasses.replace(c, source=Path(fmus) / c.source.name) for c in sc.components))


@pytest.fixture(scope="module")
def fmu_runs(product_fmus, tmp_path_factory):
    """FMU runs of run seeds s0 and s0 + 2, each written and reported like `insfmu run --report`."""
    sc = window(product_fmus)
    runs = {}
    for k in (0, 2):
        result = run(dataclasses.replace(sc, seed=sc.seed + k))
        folder = tmp_path_factory.mktemp(f"fmu_run_{k}")
        write_run(folder, result)
        runs[k] = (result, build(folder))
    return sc, runs


@pytest.fixture(scope="module")
def batch(fmu_runs):
    sc, _ = fmu_runs
    recorder = LaneRecorder(sc, [0, 2])
    reducer = FigureReducer(4, 0.0, float(STOP))
    timings = run_lanes(sc, run_seeds(sc.seed, 4), [recorder, reducer], compiled=True)   # the per-tick walk: test_compiled_ticks
    return recorder, reducer, timings


def test_lane_k_is_the_fmu_run_of_seed_k_bit_for_bit(fmu_runs, batch):
    _, runs = fmu_runs
    recorder, _, timings = batch
    assert timings["lanes_stepped"]["Trajectory"] == 1            # alike in every lane: stepped once
    assert timings["compiled"]
    assert timings["lanes_stepped"]["ImuSensor"] == 4
    for k, (result, _) in runs.items():
        lane = recorder.result(k, timings)
        assert lane.columns == result.columns
        assert np.array_equal(lane.time, result.time)
        differ = [c for j, c in enumerate(result.columns) if not np.array_equal(lane.values[:, j], result.values[:, j])]
        assert differ == [], f"lane {k} differs from the FMU run in {differ[:5]}"
    # the lanes are different runs: the noise differs from lane 0 to lane 2
    j = result.columns.index("Strapdown.r_i[1]")
    assert not np.array_equal(recorder.values[0][:, j], recorder.values[1][:, j])


def test_a_bound_seed_is_the_same_in_every_lane_and_its_fmu_run(product_fmus):
    """ImuSensor.seed bound: every lane draws the ISA errors of that seed, each lane still
    the FMU run of its run seed (the Mount upstream is free: the ISA is stepped per lane;
    the Gnss, free and without outage, draws other fixes in each lane)."""
    sc = window(product_fmus, Fraction(2)).with_parameters({"ImuSensor": {"seed": 77}, "Gnss": {"outages": ""},
                                                            "Strapdown": {"velocity_update": False}})
    sc = dataclasses.replace(sc, recorded=sc.recorded + ("ImuSensor.*", "Gnss.*"))
    recorder = LaneRecorder(sc, [0, 1])
    timings = run_lanes(sc, run_seeds(sc.seed, 2), [recorder])
    assert timings["lanes_stepped"]["ImuSensor"] == 2
    for k in (0, 1):
        result = run(dataclasses.replace(sc, seed=sc.seed + k))
        assert np.array_equal(recorder.result(k, timings).values, result.values), k
    isa = [j for j, c in enumerate(result.columns) if c.startswith("ImuSensor.")]
    assert np.array_equal(recorder.values[0][:, isa], recorder.values[1][:, isa])
    gnss = result.columns.index("Gnss.fix_r_i[1]")
    assert not np.array_equal(recorder.values[0][:, gnss], recorder.values[1][:, gnss])


def test_campaign_figures_are_the_report_figures_of_the_fmu_run(fmu_runs, batch):
    sc, runs = fmu_runs
    _, reducer, _ = batch
    from insfmu.study.campaign import _isa
    for k, (_, report) in runs.items():
        figures = reducer.figures(k, _isa(sc))
        assert list(figures["segments"]) == list(report["segments"])
        assert set(figures["segments"]) >= {"whole run", "release to first fix", "release to first velocity update"}
        for name, expected in report["segments"].items():
            assert figures["segments"][name] == pytest.approx(expected, rel=1e-12, abs=0), name
        assert figures["requirements"] == report["requirements"]
        assert figures["final"] == pytest.approx(report["final"], rel=1e-12)


def test_runs_do_not_depend_on_the_grouping_into_workers(fmu_runs, tmp_path):
    sc, runs = fmu_runs
    short = dataclasses.replace(sc, stop_time=Fraction(2)).with_parameters({"Strapdown": {"velocity_update": False}})
    one = run_campaign(short, 3, workers=1, out=tmp_path / "one")
    two = run_campaign(short, 3, workers=2, out=tmp_path / "two")
    assert (tmp_path / "one" / "runs.csv").read_text() == (tmp_path / "two" / "runs.csv").read_text()
    assert np.array_equal(one.envelopes, two.envelopes)
    assert one.envelopes.shape == (len(one.envelope_time), len(ENVELOPE), 5)
    # envelopes bracket the runs: the 0th percentile of |δr| at the end is the least final |δr|
    finals = [f["final"]["position"] for f in one.figures]
    assert one.envelopes[-1, 0, 0] == pytest.approx(min(finals), rel=1e-6)
    assert one.envelopes[-1, 0, -1] == pytest.approx(max(finals), rel=1e-6)
    info = json.loads((tmp_path / "one" / "batch.json").read_text())
    assert info["runs"] == 3 and info["imu_samples"] == 3 * 400


def test_buffered_per_run_streams_draw_what_one_generator_draws_alone():
    """numpy's generators give the same values whatever the number drawn per call: the
    buffer (refilled every BUFFER draws) must reproduce one-at-a-time draws."""
    streams = RandomStreams([11, 12], 2, ("a", "b"))
    alone = [np.random.default_rng(np.random.SeedSequence(s).spawn(2)[1]) for s in (11, 12)]
    got = np.concatenate([streams.normal("b", (3,)) for _ in range(BUFFER)], axis=1)  # crosses refills
    expected = np.stack([np.concatenate([g.standard_normal(3) for _ in range(BUFFER)]) for g in alone])
    assert np.array_equal(got, expected)
    streams.unit("a")
    with pytest.raises(RuntimeError, match="random stream 'a' is drawn with both random and standard_normal"):
        streams.normal("a")


def test_a_scenario_with_a_foreign_fmu_is_refused_by_name(test_fmus):
    sc = scenario([component(test_fmus, "G", "Gain", "0.1")])
    with pytest.raises(BatchError, match=r"component 'G': .*Gain.fmu is the FMU 'Gain', not an insfmu block"):
        run_lanes(sc, [1])


def test_batch_cli_errors_name_the_option(capsys):
    assert main(["batch", str(ALDEBARAN), "--runs", "0"]) == 2
    assert "--runs 0: give at least 1" in capsys.readouterr().err
    assert main(["batch", str(ALDEBARAN), "--runs", "2", "--seed", "-1"]) == 2
    assert "seed=-1" in capsys.readouterr().err


def test_batch_cli_writes_one_row_per_run_and_prints_the_spread(tmp_path, capsys):
    seed = ssp.load(ALDEBARAN).seed
    code = main(["batch", str(ALDEBARAN), "--runs", "3", "--workers", "1", "--stop-time", "1",
                 "--set", "Strapdown.velocity_update=false", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    assert f"3 runs (seeds {seed}…{seed + 2})" in out and "runs passing" in out
    rows = (tmp_path / "runs.csv").read_text().splitlines()
    assert [r.split(",")[:2] for r in rows[1:]] == [[str(k), str(seed + k)] for k in range(3)]
    assert (tmp_path / "envelopes.csv").read_text().count("\n") == 1 + 3  # header, rows at 0, 0.5, 1 s
    for name in ENVELOPE_PLOTS:
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_segments_that_end_at_other_rows_in_each_lane_fold_as_row_by_row(monkeypatch):
    """Rows folded four at a time: lane k's position error at row i is (i + 1)(k + 1) m, its
    first fix at row 2 (lane 0), 6 (lane 1) or never (lane 2), so that "release to first fix"
    is a segment that ends inside a block, at a block's first row, or not at all, and its
    maximum is the error at its last row (its rows included, the later ones not)."""
    from types import SimpleNamespace

    from insfmu.cosim.batch import Lanes
    from insfmu.study.analysis import OUTPUTS

    monkeypatch.setattr(FigureReducer, "ROWS_FOLDED_AT_ONCE", 4 * 3)
    values = {name: np.zeros((1, size)) for name, size in OUTPUTS.items()}
    values["q_bi"][:, 0] = 1.0
    values["r_i"][:, 0], values["v_i"][:, 1] = 7e6, 7e3   # an orbit: the RSW frame is defined
    nav = {**{name: np.repeat(v, 3, axis=0) for name, v in values.items()},
           "fixes_used": np.zeros(3), "velocity_updates": np.zeros(3)}
    lanes = Lanes(3, {"Trajectory": SimpleNamespace(out=values), "Strapdown": SimpleNamespace(out=nav)})
    reducer = FigureReducer(3, 0.0, 4.5)
    first_fix = {0: 2, 1: 6}
    for row in range(10):
        nav["r_i"][:, 1] = (row + 1) * np.arange(1, 4)
        nav["fixes_used"][:] = [row >= first_fix.get(k, 99) for k in range(3)]
        reducer.record(row, 0.5 * row, lanes)
    for k in range(3):
        figures = reducer.figures(k, None)["segments"]
        assert figures["whole run"]["position"] == 10 * (k + 1)
        if k in first_fix:
            segment = figures["release to first fix"]
            assert (segment["end"], segment["position"]) == (0.5 * first_fix[k], (first_fix[k] + 1) * (k + 1))
        else:
            assert "release to first fix" not in figures
        assert reducer.figures(k, None)["final"]["position"] == 10 * (k + 1)


def test_a_run_whose_outputs_go_non_finite_gives_no_figure():
    """The figure reducer refuses a lane whose navigation is NaN, naming its seed, the
    variable and the time; a shared truth that is not finite is every run's."""
    from types import SimpleNamespace

    from insfmu.cosim.batch import Lanes
    from insfmu.study.analysis import OUTPUTS

    def outputs(n):
        values = {name: np.zeros((n, size)) for name, size in OUTPUTS.items()}
        values["q_bi"][:, 0] = 1.0
        values["r_i"][:, 0], values["v_i"][:, 1] = 7e6, 7e3   # an orbit: the RSW frame is defined
        return values

    truth, nav = outputs(1), {**outputs(3), "fixes_used": np.zeros(3), "velocity_updates": np.zeros(3)}
    lanes = Lanes(3, {"Trajectory": SimpleNamespace(out=truth), "Strapdown": SimpleNamespace(out=nav)})
    reducer = FigureReducer(3, 0.0, 10.0, seeds=[7, 8, 9])
    reducer.record(0, 0.0, lanes)
    nav["v_i"][1, 2] = np.nan
    with pytest.raises(BatchFailure, match=r"^the run of seed 8: Strapdown.v_i is not finite at t = 2.5 s \(the first "
                                         r"value that is not; no figure or pass_fraction is computed from it\)$"):
        reducer.record(1, 2.5, lanes)
    truth["r_i"][0, 0] = np.inf
    with pytest.raises(BatchFailure, match=r"^every run: Trajectory.r_i is not finite at t = 3 s"):
        reducer.record(2, 3.0, lanes)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_batch_that_fails_while_it_runs_is_a_failed_run_not_bad_input(tmp_path, capsys, workers):
    """A 400 Hz sensor on the scenario's 5 ms steps is a valid value that fails at the first
    sample: exit 1 (a failed simulation), the block, call and time named, the folder marked
    failed; in this process and in worker processes alike."""
    out = tmp_path / "out"
    assert main(["batch", str(ALDEBARAN), "--runs", "2", "--workers", str(workers), "--stop-time", "1",
                 "--set", "ImuSensor.sample_rate_hz=400", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "insfmu batch: the batch failed" in err and "component 'ImuSensor': step at t = 0 s failed" in err, err
    assert "differs from the sample period" in err
    assert (out / "failure.txt").is_file()
