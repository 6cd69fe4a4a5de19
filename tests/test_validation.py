"""The validation scenarios (scenarios/validation, issue 6 item 4) and their report runner."""
import dataclasses
import importlib.util
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_close_tree
from fmpy import read_model_description

from insfmu.cosim import ssp
from insfmu.cosim.schedule import make_schedule
from insfmu.study import validation_report

ROOT = Path(__file__).resolve().parent.parent
FOLDER = ROOT / "scenarios" / "validation"
DEFAULT = ROOT / "scenarios" / "aldebaran"
CASES = json.loads((FOLDER / "cases.json").read_text())
ISA = ("ImuSensor", "SensorCorrection")


def _generator():
    spec = importlib.util.spec_from_file_location("validation_generate", FOLDER / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _relocated(scenario, fmus: Path):
    return dataclasses.replace(scenario, components=tuple(
        dataclasses.replace(c, source=fmus / c.source.name) for c in scenario.components))


def _plain(scenario):
    """The scenario without where it was read from (the sources' text is relative to it)."""
    return dataclasses.replace(scenario, origin=None, components=tuple(
        dataclasses.replace(c, source_text="") for c in scenario.components))


def _fmu_defaults(fmus: Path) -> dict[str, dict]:
    defaults = {}
    for name in ("Trajectory", "Mount", "ImuSensor", "SensorCorrection", "Gnss", "Strapdown"):
        model = read_model_description(str(fmus / f"{name}.fmu"))
        defaults[name] = {v.name: v.start for v in model.modelVariables if v.causality == "parameter"}
    return defaults


def test_every_case_has_its_folder_and_nothing_else():
    folders = {p.name for p in FOLDER.iterdir() if (p / "SystemStructure.ssd").exists()}
    assert folders == set(CASES)
    families = {c["family"] for c in CASES.values()}
    assert {"ideal_rate", "initial_velocity_error", "initial_attitude_error", "calibration",
            "temperature_error", "random_walk", "hybridisation"} <= families
    assert sorted(c["value"] for c in CASES.values() if c["family"] == "ideal_rate") == [50, 100, 200, 400]
    assert sorted(c["value"] for c in CASES.values() if c["family"] == "initial_velocity_error") == \
        [0.0, 0.5, 1.0, 1.5, 2.0]
    assert sorted(c["value"] for c in CASES.values() if c["family"] == "initial_attitude_error") == \
        [0.0, 0.005, 0.01, 0.05, 0.1]
    assert sorted(c["value"] for c in CASES.values() if c["family"] == "temperature_error") == [0, 1, 5, 10]


def test_committed_scenarios_are_what_the_generator_writes():
    """cases.json and the case folders, written on another machine, against the generator
    here: exact but for computed numbers (the replay's release state, the spline bounds),
    which agree to ACROSS_MACHINES; the spline bounds come from third differences of the
    gravity (some six digits cancel), so to 1e-3."""
    generator = _generator()
    generated = json.loads(json.dumps(generator.cases()))
    committed = json.loads(json.dumps(CASES))
    bounds = {name: case.pop("spline_error_bounds") for name, case in generated.items() if "spline_error_bounds" in case}
    assert bounds, "the replay case states its spline bounds"
    assert_close_tree(bounds, {name: committed[name].pop("spline_error_bounds") for name in bounds}, rel=1e-3,
                      where="spline_error_bounds")
    assert_close_tree(generated, committed, where="cases.json")
    default = ssp.load(DEFAULT)
    for name, case in CASES.items():
        expected = generator.scenario(name, case, default)
        found = ssp.load(FOLDER / name)
        assert_close_tree(_plain(found), _plain(expected), where=name)


@pytest.mark.parametrize("name", list(CASES))
def test_case_loads_and_validates(name, product_fmus):
    scenario = _relocated(ssp.load(FOLDER / name), product_fmus)
    ssp.check(scenario)
    schedule = make_schedule(scenario)
    rate = CASES[name]["rate_hz"] or 200
    assert schedule.base_step == Fraction(1, rate)


def test_each_case_differs_from_the_default_only_by_what_it_claims(product_fmus):
    default = ssp.load(DEFAULT)
    fmu_defaults = _fmu_defaults(product_fmus)
    for name, case in CASES.items():
        scenario = ssp.load(FOLDER / name)
        assert scenario.connections == default.connections, name
        for field in ("start_time", "seed", "recorded", "output_interval"):
            assert getattr(scenario, field) == getattr(default, field), (name, field)
        own_stop = case.get("stop_time")
        assert scenario.stop_time == (default.stop_time if own_stop is None else Fraction(str(own_stop))), name
        step = Fraction(1, case["rate_hz"]) if case["rate_hz"] else None
        assert scenario.base_step == (step or default.base_step), name
        for c in scenario.components:
            d = default.component(c.name)
            assert c.connectors == d.connectors and c.source == d.source, (name, c.name)
            assert c.step == (d.step if c.name == "Gnss" else step or d.step), (name, c.name)  # its own rate
            # exactly the claimed parameters are bound, with the claimed values
            claimed = {p: str((FOLDER / name / v).resolve()) if ssp.is_file_parameter(p, v) else v
                       for p, v in case["overrides"].get(c.name, {}).items()}  # files: relative to the .ssd
            assert c.parameters == {**d.parameters, **claimed}, (name, c.name)
            for parameter in c.parameters:
                assert parameter in fmu_defaults[c.name], (name, c.name, parameter)
        for isa in ISA:  # the sensor's rate follows the INS step, and both ISA blocks agree
            effective = {**fmu_defaults[isa], **scenario.component(isa).parameters}
            assert Fraction(1) / Fraction(str(float(effective["sample_rate_hz"]))) == scenario.component(isa).step
        assert scenario.component("ImuSensor").parameters == scenario.component("SensorCorrection").parameters


def test_a_family_varies_one_thing():
    for family in {c["family"] for c in CASES.values()}:
        members = [c for c in CASES.values() if c["family"] == family]
        keys = {(comp, p) for c in members for comp, ps in c["overrides"].items() for p in ps}
        values = [tuple(sorted((comp, p, v) for comp, ps in c["overrides"].items() for p, v in ps.items()))
                  for c in members]
        assert len(set(values)) == len(values), family  # no two cases alike
        if len(members) > 1 and family not in ("calibration", "hybridisation"):
            varying = {k for k in keys if len({dict(((comp, p), v) for comp, p, v in val).get(k) for val in values}) > 1}
            assert varying, family
            assert {p for _, p in varying} <= {"initial_v_error_i[1]", "sample_rate_hz", "temperature_max_error_c",
                                             "gyro_random_max_deg_h", "fix_interval",
                                             *(f"initial_attitude_error_b[{k}]" for k in (1, 2, 3)),
                                             *(f"attitude_law{k}" for k in ("", "_axis", "_rate", "_period",
                                                                             "_start", "_end"))}, family


def test_unknown_case_is_refused():
    with pytest.raises(ValueError, match="unknown case or family 'no_such'"):
        validation_report.select(["no_such"], CASES)
    assert validation_report.select(["ideal_rate"], CASES) == [f"ideal_rate_{f}hz" for f in (50, 100, 200, 400)]


def test_runner_writes_its_report_on_a_short_window(product_fmus, tmp_path):
    names = ["ideal_rate_50hz", "ideal_rate_100hz", "velocity_error_1"]
    report = validation_report.run_cases(names, stop_time=2.0, out=tmp_path, fmus=product_fmus,
                                         overrides={"Strapdown": {"velocity_update": False}})
    assert (tmp_path / "validation.md").stat().st_size > 0
    written = json.loads((tmp_path / "validation.json").read_text())
    assert list(written["cases"]) == names and written["stop_time"] == 2.0
    for name in names:
        assert written["cases"][name]["final"]["time"] == pytest.approx(2.0)
    # ideal sensors, free navigation: only the algorithm's error, far below a millimetre in 2 s,
    # and smaller at 100 Hz than at 50 Hz
    e50, e100 = (report["cases"][n]["final"]["position"] for n in names[:2])
    assert 0 < e100 < e50 < 1e-3
    # 1 m/s initial velocity error along x, no fix in 2 s (GNSS outage to 35 s): ≈ 2 m
    assert report["cases"]["velocity_error_1"]["final"]["position"] == pytest.approx(2.0, rel=0.05)
    findings = {f["name"]: f for f in written["findings"]}
    rate = findings["ideal sensors: E(f) = a/f^b"]
    assert rate["trend_agrees"] is True and rate["magnitude_agrees"] is None
    table11 = findings["table 11: initial velocity error"]
    assert table11["rows"][0]["source_position_m"] == 52.0
    assert table11["rows"][0]["position_agrees"] is None  # the window never reaches the first fix
    text = (tmp_path / "validation.md").read_text()
    assert "table 11" in text and "velocity_error_1" in text and "stopped at 2 s" in text
    # the findings can be recomputed from the JSON alone, to the same result
    assert validation_report.rerender(tmp_path)["findings"] == written["findings"]


def test_jobs_share_the_cases_and_write_one_report_equal_to_one_process(product_fmus, tmp_path):
    names = ["velocity_error_0", "velocity_error_1", "ideal_rate_50hz"]
    common = ["--stop-time", "2", "--fmus", str(product_fmus), "--set", "Strapdown.velocity_update=false",
              "--cases", *names]
    assert validation_report.main([*common, "--jobs", "2", "--out", str(tmp_path / "two")]) == 0
    assert validation_report.main([*common, "--out", str(tmp_path / "one")]) == 0
    two, one = (json.loads((tmp_path / d / "validation.json").read_text()) for d in ("two", "one"))
    assert list(two["cases"]) == list(one["cases"]) and set(names) == set(one["cases"])
    strip = lambda r: {n: {k: v for k, v in c.items() if k != "draws"} for n, c in r["cases"].items()}
    assert strip(two) == strip(one) and two["findings"] == one["findings"]
    assert sorted(p.name for p in (tmp_path / "two").iterdir()) == ["cases", "validation.json", "validation.md"]
    assert validation_report.main(["--jobs", "0"]) == 2


# -- the replay of a recorded orbit (family "replay") ------------------------------------

REPLAY = "replay_orbit_i79"


def _orbit_columns():
    from trajectory_fmu.replay import read_replay_csv
    columns = read_replay_csv(_generator().ORBIT_CSV)
    return columns["time"], np.stack([columns[k] for k in ("x", "y", "z")], -1), \
        np.stack([columns[k] for k in ("vx", "vy", "vz")], -1)


def _zonal_potential(r_i):
    """U = μ/r [1 − Σ J_n (a/r)^n P_n(z/r)], n = 2..4 (the potential of insfmu.physics.earth.gravity_i)."""
    from insfmu.physics.earth import A_WGS84, J_ZONAL, MU_EARTH
    r = np.linalg.norm(r_i, axis=-1)
    u = r_i[..., 2] / r
    legendre = {2: (3 * u**2 - 1) / 2, 3: (5 * u**3 - 3 * u) / 2, 4: (35 * u**4 - 30 * u**2 + 3) / 8}
    return MU_EARTH / r * (1 - sum(J_ZONAL[n] * (A_WGS84 / r) ** n * legendre[n] for n in (2, 3, 4)))


def test_recorded_orbit_in_the_repo_is_what_the_generator_writes(tmp_path):
    generator = _generator()
    first, second = generator.write_orbit(tmp_path / "a.csv"), generator.write_orbit(tmp_path / "b.csv")
    assert first.read_bytes() == second.read_bytes()  # same machine: bit for bit
    # the committed file was written on another machine, whose CPU may move the propagation's
    # last bits and so, rarely, a printed digit (1e-7 m, 1e-10 m/s): same layout and times,
    # values to ten printed digits, 1e-6 m and 1e-9 m/s, the bounds the test below holds for a
    # far larger change (a propagation at other tolerances and steps)
    here, there = np.loadtxt(first, delimiter=",", skiprows=1), np.loadtxt(generator.ORBIT_CSV, delimiter=",", skiprows=1)
    assert here.shape == there.shape and np.array_equal(here[:, 0], there[:, 0])
    assert np.abs(here[:, 1:4] - there[:, 1:4]).max() <= 1e-6
    assert np.abs(here[:, 4:] - there[:, 4:]).max() <= 1e-9
    committed = generator.ORBIT_CSV.read_bytes()
    assert len(committed) < 700_000
    lines = committed.decode("ascii").splitlines()
    assert lines[0] == "time,x,y,z,vx,vy,vz" and len(lines) == 1 + 6001
    t, _, _ = _orbit_columns()
    assert np.array_equal(t, np.arange(6001) / 10)
    # the case names the file relative to its .ssd; the loader makes it absolute
    assert CASES[REPLAY]["overrides"]["Trajectory"] == {"motion": "replay", "replay_file": generator.ORBIT_REPLAY_FILE}
    loaded = ssp.load(FOLDER / REPLAY).components[0].parameters["replay_file"]
    assert Path(loaded) == generator.ORBIT_CSV.resolve()


def test_recorded_orbit_has_the_claimed_elements_and_conserves_what_zonal_gravity_conserves():
    from insfmu.physics.earth import A_WGS84, MU_EARTH, gravity_i
    t, r, v = _orbit_columns()
    # osculating elements of the first row: i = 79°, e = 0.01, perigee altitude 600 km
    h = np.cross(r, v)
    e_vec = np.cross(v[0], h[0]) / MU_EARTH - r[0] / np.linalg.norm(r[0])
    energy_kepler = 0.5 * np.sum(v**2, -1) - MU_EARTH / np.linalg.norm(r, axis=-1)
    a = -MU_EARTH / (2 * energy_kepler[0])
    assert np.degrees(np.arccos(h[0, 2] / np.linalg.norm(h[0]))) == pytest.approx(79.0, abs=1e-6)
    assert np.linalg.norm(e_vec) == pytest.approx(0.01, abs=1e-6)
    assert a * (1 - np.linalg.norm(e_vec)) - A_WGS84 == pytest.approx(600e3, abs=0.1)
    # the test's potential is the one of gravity_i (central differences, 1 m)
    point = r[3000]
    gradient = [(_zonal_potential(point + d) - _zonal_potential(point - d)) / 2 for d in np.eye(3)]
    assert np.abs(np.array(gradient) - gravity_i(point, 4)).max() < 1e-7
    # the zonal field is static and axisymmetric: energy v²/2 − U and h_z are constants;
    # what changes is only rounding (1e-7 m, 1e-10 m/s) and propagation error
    energy = 0.5 * np.sum(v**2, -1) - _zonal_potential(r)
    assert np.ptp(energy) < 1e-4                       # J/kg, of |E| ≈ 2.8e7
    assert np.ptp(h[:, 2]) < 0.05                      # m²/s, of |h| ≈ 5.3e10
    # ... while J2 shows in what it does not conserve (two-body energy, the plane's other components)
    assert np.ptp(energy_kepler) > 1e3 and np.ptp(h[:, 0]) > 1e6


def test_recorded_orbit_agrees_with_a_propagation_at_other_tolerances():
    generator = _generator()
    t, r, v = _orbit_columns()
    rows = np.arange(0, 6001, 250)
    other = generator.propagate_orbit(t, rtol=3e-14, atol=(1e-9,) * 3 + (1e-12,) * 3, max_step=np.inf)
    assert np.abs(other[rows, :3] - r[rows]).max() < 1e-6
    assert np.abs(other[rows, 3:] - v[rows]).max() < 1e-9


def test_replay_case_short_window(product_fmus, tmp_path, monkeypatch):
    """The case runs from any working directory (replay_file is relative to the case's
    .ssd), its errors are the algorithm's and the CSV's rounding (< 1 µm in 2 s), and the
    truth starts on the CSV's first row, where the Strapdown starts too."""
    from insfmu.cosim.batch import run_lanes, run_seeds
    monkeypatch.chdir(tmp_path)
    assert ssp.load(FOLDER / REPLAY).stop_time == 600
    report = validation_report.run_cases([REPLAY], stop_time=2, out=tmp_path, fmus=product_fmus)
    case = report["cases"][REPLAY]
    whole = case["segments"]["whole run"]
    assert list(case["segments"]) == ["whole run"]  # free navigation: no fix, no velocity update
    assert 0 < whole["position"] < 1e-6 and 0 < whole["velocity"] < 1e-9
    assert max(whole[a] for a in ("roll", "pitch", "yaw")) < 1e-10
    finding = {f["name"]: f for f in report["findings"]}["replay of a recorded orbit (i ≈ 79°)"]
    assert finding["trend_agrees"] is None and finding["magnitude_agrees"] is None
    assert "only says" in finding["why"] and "rounding" in finding["why"] and "stopped at 2 s" in finding["why"]
    assert [row["segment"] for row in finding["rows"]] == ["whole run"]

    class First:
        rows = []

        def record(self, row, time, lanes):
            self.rows.append((time, *(lanes.output(c, x)[0].copy() for c in ("Trajectory", "Strapdown")
                                      for x in ("r_i", "v_i", "q_bi"))))

    first = First()
    scenario = validation_report.prepare(REPLAY, stop_time=0.5, fmus=product_fmus)
    run_lanes(scenario, run_seeds(scenario.seed, 1), [first])
    time, r_true, v_true, q_true, r_nav, v_nav, q_nav = first.rows[0]
    _, r, v = _orbit_columns()
    assert time == 0.0
    assert np.array_equal(r_true, r[0]) and np.array_equal(v_true, v[0])
    assert np.array_equal(r_nav, r_true) and np.array_equal(v_nav, v_true)
    assert np.abs(np.abs(np.dot(q_nav, q_true)) - 1) < 1e-15


def test_replay_case_stops_at_the_end_of_its_data_and_starts_the_strapdown_on_the_truth():
    case, scenario = CASES[REPLAY], ssp.load(FOLDER / REPLAY)
    assert scenario.stop_time == Fraction(str(case["stop_time"])) == 600
    # the Strapdown starts on the truth at t = 0 (nav_fmu.handover.release_state of the replay)
    from nav_fmu.handover import release_state
    trajectory = {**case["overrides"]["Trajectory"], "replay_file": str(_generator().ORBIT_CSV)}
    start = release_state(trajectory, 0.0)
    assert {k: scenario.component("Strapdown").parameters[k] for k in start} == start


# -- the sensitivity to attitude functions (family "attitude_function", source §7.1.2) ---
ATTITUDE = ["attitude_function_none", "attitude_function_y_early", "attitude_function_z_early",
            "attitude_function_x_early", "attitude_function_y_late"]


def test_attitude_function_family_varies_only_the_attitude_law():
    members = {n: c for n, c in CASES.items() if c["family"] == "attitude_function"}
    assert list(members) == ATTITUDE
    reference = CASES["ideal_rate_200hz"]["overrides"]
    for name, case in members.items():
        assert case["rate_hz"] == 200
        assert {k: v for k, v in case["overrides"].items() if k != "Trajectory"} == reference, name
        law = case["overrides"]["Trajectory"]
        assert set(law) <= {"attitude_law", "attitude_law_axis", "attitude_law_rate", "attitude_law_period",
                            "attitude_law_start", "attitude_law_end"}, name
    assert CASES["attitude_function_none"]["overrides"]["Trajectory"] == {"attitude_law": "none"}
    axes = {n: c["overrides"]["Trajectory"].get("attitude_law_axis") for n, c in members.items()}
    assert axes == dict(zip(ATTITUDE, [None, 2, 3, 1, 2]))


def test_attitude_functions_on_a_short_window(product_fmus, tmp_path):
    """0–60 s (the early laws' window): the five cases through the runner, and the error each
    law adds to the reference's, δr(case) − δr(reference) as vectors: larger for the rates
    orthogonal to the thrust (body y, z) than along it (body x), and none for the late law,
    whose window (285–345 s) is not reached (bit for bit the reference)."""
    from insfmu.cosim.batch import run_lanes, run_seeds
    stop = 60.0
    report = validation_report.run_cases(ATTITUDE, stop_time=stop, out=tmp_path, fmus=product_fmus)
    final = {n: report["cases"][n]["final"] for n in ATTITUDE}
    print({n.removeprefix("attitude_function_"): (f["position"], f["velocity"]) for n, f in final.items()})
    assert final["attitude_function_y_late"] == final["attitude_function_none"]
    # ideal sensors, free navigation: the algorithm's floor (mostly the stage-1 ignition's step,
    # ≈ 2.8 mm), which each early law moves by about 1 % only
    reference = final["attitude_function_none"]["position"]
    assert 1e-3 < reference < 1e-2
    for name in ATTITUDE[1:4]:
        assert final[name]["position"] != reference and abs(final[name]["position"] / reference - 1) < 0.03
    finding = {f["name"]: f for f in report["findings"]}["sensitivity to attitude functions"]
    assert [row["case"] for row in finding["rows"]] == ATTITUDE
    assert finding["magnitude_agrees"] is None and finding["trend_agrees"] is True
    assert "left out of the trend" in finding["why"] and "stopped at 60 s" in finding["why"]

    class Last:
        error = None

        def record(self, row, time, lanes):
            self.error = lanes.output("Strapdown", "r_i")[0] - lanes.output("Trajectory", "r_i")[0]

    errors = {}
    for name in ATTITUDE[:4]:
        scenario = validation_report.prepare(name, stop_time=stop, fmus=product_fmus)
        last = Last()
        run_lanes(scenario, run_seeds(scenario.seed, 1), [last])
        errors[name] = last.error.copy()
    assert np.linalg.norm(errors["attitude_function_none"]) == pytest.approx(reference, rel=1e-12)
    added = {n.removeprefix("attitude_function_"): float(np.linalg.norm(errors[n] - errors[ATTITUDE[0]]))
             for n in ATTITUDE[1:4]}
    print("added by the law:", added)
    # about x the law is not error-free: the profile's f_b is 17–36° off body x in stage 1
    assert min(added["y_early"], added["z_early"]) > 1.5 * added["x_early"] > 0
    # the finding's added errors (from the runner's final error vectors) are these
    rows = {row["case"].removeprefix("attitude_function_"): row["added_position_m"] for row in finding["rows"]}
    assert {k: rows[k] for k in added} == pytest.approx(added, rel=1e-12) and rows["y_late"] == 0.0


def test_a_stopped_run_resumes_from_the_finished_cases(product_fmus, tmp_path, monkeypatch):
    names = ["velocity_error_0", "velocity_error_1"]
    options = dict(stop_time=1.0, out=tmp_path, fmus=product_fmus, overrides={"Strapdown": {"velocity_update": False}})
    first = validation_report.run_cases(names, **options)
    assert sorted(p.name for p in (tmp_path / "cases").iterdir()) == [f"{n}.json" for n in names]

    def must_not_run(*args, **kwargs):
        raise AssertionError("a finished case was run again")
    monkeypatch.setattr(validation_report, "run_case", must_not_run)
    again = validation_report.run_cases(names, **options)
    assert json.dumps(again["cases"], default=str) == json.dumps(first["cases"], default=str)
    with pytest.raises(AssertionError, match="run again"):  # other settings: the case runs
        validation_report.run_cases(names, **{**options, "stop_time": 0.5})
