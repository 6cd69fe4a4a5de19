"""The validation set (issue 16 item 3): the source's §7 set is the campaign file
scenarios/campaigns/validation.toml and its replay case validation_replay.toml, whose
scenario and recorded orbit scenarios/validation/generate.py writes; the report beside the
source is insfmu/study/validation_report.py (its verdicts: tests/test_validation_report.py)."""
import dataclasses
import importlib.util
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_close_tree

from insfmu.cosim import ssp
from insfmu.study import campaign_cluster, campaign_file, validation_report

ROOT = Path(__file__).resolve().parent.parent
FOLDER = ROOT / "scenarios" / "validation"
DEFAULT = ROOT / "scenarios" / "aldebaran"
CAMPAIGNS = ROOT / "scenarios" / "campaigns"


def _generator():
    spec = importlib.util.spec_from_file_location("validation_generate", FOLDER / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _plain(scenario):
    """The scenario without where it was read from (the sources' text is relative to it)."""
    return dataclasses.replace(scenario, origin=None, components=tuple(
        dataclasses.replace(c, source_text="") for c in scenario.components))


def test_the_folder_holds_the_replay_scenario_its_data_and_generator_only():
    assert sorted(p.name for p in FOLDER.iterdir() if p.name != "__pycache__") == \
        ["data", "generate.py", "replay_orbit_i79"]


def test_the_committed_replay_scenario_is_what_the_generator_writes():
    """Written on another machine: exact but for the replay's release state (computed), to
    assert_close_tree's default tolerance."""
    generator = _generator()
    expected = generator.scenario(generator.replay_case(), ssp.load(DEFAULT))
    assert_close_tree(_plain(ssp.load(FOLDER / REPLAY)), _plain(expected), where=REPLAY)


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
    # the scenario names the file relative to its .ssd; the loader makes it absolute
    assert generator.replay_case()["overrides"]["Trajectory"] == {"motion": "replay",
                                                                    "replay_file": generator.ORBIT_REPLAY_FILE}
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


def test_the_replay_campaign_runs_from_any_folder_on_a_short_window(tmp_path, monkeypatch):
    """replay_file is relative to the scenario's .ssd: the campaign runs from any working
    directory; over 0–2 s its errors are the algorithm's and the CSV's rounding (< 1 µm)."""
    monkeypatch.chdir(tmp_path)
    assert ssp.load(FOLDER / REPLAY).stop_time == 600
    campaign = campaign_file.load(CAMPAIGNS / "validation_replay.toml", stop_time=2.0)
    summary = campaign_cluster.run(campaign, tmp_path / "replay", in_process=True)
    assert summary["run"] == 1 and not summary["failed"]
    finding = validation_report.replay(validation_report.read_table(tmp_path / "replay"), validation_report.load_values(),
                                       {})
    row = finding.rows[0]
    assert row["end [s]"] == 2.0
    assert 0 < row["max ‖δr‖ [m]"] < 1e-6 and 0 < row["max ‖δv‖ [m/s]"] < 1e-9
    assert row["max attitude error [rad]"] < 1e-10
    assert finding.trend is None and finding.magnitude is None


def test_the_replay_stops_at_the_end_of_its_data_and_starts_the_strapdown_on_the_truth():
    generator = _generator()
    case, scenario = generator.replay_case(), ssp.load(FOLDER / REPLAY)
    assert scenario.stop_time == Fraction(str(case["stop_time"])) == 600
    from nav_fmu.handover import release_state
    trajectory = {**case["overrides"]["Trajectory"], "replay_file": str(generator.ORBIT_CSV)}
    start = release_state(trajectory, 0.0)
    assert {k: scenario.component("Strapdown").parameters[k] for k in start} == start


def test_the_attitude_functions_of_the_validation_campaign_on_a_short_window(tmp_path):
    """0–60 s (the early laws' window), the reference (ideal sensors at 200 Hz) and the three
    early laws of validation.toml: the error each law adds to the reference's (the final δr in
    RSW, as vectors) is larger for the rates orthogonal to the thrust (body y, z) than along
    it (body x), so the verdict holds; about x it is not zero (the profile's f_b is 17–36° off
    body x in stage 1)."""
    campaign = campaign_file.load(CAMPAIGNS / "validation.toml", stop_time=60.0)
    chosen = [c for c in campaign.cases if c.name == "7.1.1 ideal sensors at the INS rate=200.0"
              or c.family == "7.1.2 attitude function early about axis"]
    campaign = dataclasses.replace(campaign, cases=tuple(chosen), draws=1)
    assert campaign_cluster.run(campaign, tmp_path, in_process=True)["run"] == 4
    table = validation_report.read_table(tmp_path)
    finding = validation_report.attitude_functions(table, validation_report.load_values(), {})
    added = {row["law"]: row["added ‖δr‖ at the end [m]"] for row in finding.rows}
    assert min(added["early, about body y"], added["early, about body z"]) > 1.5 * added["early, about body x"] > 0
    assert finding.trend is True
    # the verdict flips when the along-x law adds the most
    for row in table.rows:
        if row["case"].endswith("axis=1"):
            row["final.position_S"] += 1.0
    assert validation_report.attitude_functions(table, validation_report.load_values(), {}).trend is False


def test_the_validation_campaign_covers_the_source_s_seventh_section():
    campaign = campaign_file.load(CAMPAIGNS / "validation.toml")
    families = {c.family for c in campaign.cases}
    assert families == {"", "7.1.1 ideal sensors at the INS rate", "7.1.2 attitude function early about axis",
                        "7.1.2 attitude function late about axis", "7.1.3 gyro scale-factor calibration",
                        "7.1.3 accelerometer scale-factor calibration", "7.1.4 temperature error",
                        "7.1.5 gyro random error", "7.3 without velocity update", "7.3 velocity update from"}
    ideal = [c.scenario(campaign.scenario) for c in campaign.cases if c.family == "7.1.1 ideal sensors at the INS rate"]
    assert [s.base_step for s in ideal] == [Fraction(1, f) for f in (50, 100, 200, 400)]
    assert all(s.component("Gnss").parameters["preset"] == "source" for s in ideal)
