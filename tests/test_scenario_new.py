"""insfmu scenario new, --fmus and the hand-over check (issue 19, items 3 and 5): a scenario
written anywhere runs there and after a copy; its navigation starts on the truth; a
bound hand-over state far from the truth is warned about; a missing FMU's message says
where it looked and how to point elsewhere."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.results import read_csv
from insfmu.physics.attitude import rotate
from insfmu.physics.earth import A_WGS84, MU_EARTH
from nav_fmu.ports import StrapdownPorts

ROOT = Path(__file__).resolve().parent.parent
ALDEBARAN = ROOT / "scenarios" / "aldebaran"
ALTITUDE, INCLINATION = 400e3, 0.9


def handover(scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = scenario.component("Strapdown").parameters
    return tuple(np.array([p[f"{name}[{k}]"] for k in range(1, n + 1)])
                 for name, n in (("initial_r_i", 3), ("initial_v_i", 3), ("initial_q_bi", 4)))


@pytest.fixture(scope="module")
def orbit_scenario(tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("written") / "orbit"
    assert main(["scenario", "new", str(dest), "--from", str(ALDEBARAN), "--motion", "circular_orbit",
                 "--set", f"Trajectory.orbit_altitude={ALTITUDE}", "--set", f"Trajectory.orbit_inclination={INCLINATION}",
                 "--stop-time", "2"]) == 0
    return dest


def test_the_hand_over_state_is_the_orbits(orbit_scenario):
    """The bound state is the circular orbit's at t0, by its physics: |r| = a + h,
    |v| = √(μ/|r|), r ⊥ v, the orbit normal at the inclination, body x along v."""
    r_i, v_i, q_bi = handover(ssp.load(orbit_scenario))
    radius = A_WGS84 + ALTITUDE
    assert np.linalg.norm(r_i) == pytest.approx(radius, rel=1e-12)
    assert np.linalg.norm(v_i) == pytest.approx(math.sqrt(MU_EARTH / radius), rel=1e-12)
    assert abs(r_i @ v_i) < 1e-9 * radius * np.linalg.norm(v_i)
    h = np.cross(r_i, v_i)
    assert math.acos(h[2] / np.linalg.norm(h)) == pytest.approx(INCLINATION, abs=1e-12)
    v_b = rotate(q_bi, v_i)
    assert v_b[0] == pytest.approx(np.linalg.norm(v_i), rel=1e-12)
    assert np.abs(v_b[1:]).max() < 1e-9 * np.linalg.norm(v_i)


def test_a_copy_runs_anywhere_without_warning(orbit_scenario, tmp_path, capsys):
    """The folder holds its FMUs: copied elsewhere it validates (no hand-over warning) and
    runs; the navigation stays within metres of the orbit over 2 s."""
    copy = tmp_path / "elsewhere" / "copy"
    shutil.copytree(orbit_scenario, copy)
    assert main(["validate", str(copy)]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(["run", str(copy), "--out", str(tmp_path / "out")]) == 0
    header, table = read_csv(tmp_path / "out" / "result.csv")
    truth = table[:, [header.index(f"Trajectory.r_i[{k}]") for k in (1, 2, 3)]]
    nav = table[:, [header.index(f"Strapdown.r_i[{k}]") for k in (1, 2, 3)]]
    assert np.linalg.norm(nav - truth, axis=1).max() < 1.0


def test_a_hand_over_state_far_from_the_truth_is_warned(capsys):
    """The default scenario flown on another motion keeps the Aldebaran release state: the
    warning names the distances, which are those of the two states."""
    assert main(["validate", str(ALDEBARAN), "--set", "Trajectory.motion=stationary"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "hand-over state" in err and "from the truth of 'Trajectory'" in err
    defaults = StrapdownPorts.parameters()
    r_i = np.array([defaults[f"initial_r_i[{k}]"][0] for k in (1, 2, 3)])
    distance = float(err.split("initial_q_bi) is ")[1].split(" m,")[0])
    # the stationary site lies on the Earth's surface, the release 12 km above it: the
    # distance is at least the altitude difference and below the Earth's diameter
    assert 12e3 * 0.9 < distance < 2 * np.linalg.norm(r_i)


def test_the_default_scenario_is_handed_over_from_its_truth(capsys):
    assert main(["validate", str(ALDEBARAN)]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_moved_scenario_names_the_path_it_tried_and_fmus_points_elsewhere(tmp_path, capsys):
    moved = tmp_path / "moved"
    shutil.copytree(ALDEBARAN, moved)
    assert main(["validate", str(moved)]) == 2
    err = capsys.readouterr().err
    assert f"looked at {(moved / '../../fmus/Trajectory.fmu').resolve()}" in err and "--fmus DIR" in err
    assert main(["validate", str(moved), "--fmus", str(ROOT / "fmus")]) == 0
    assert main(["validate", str(moved), "--fmus", str(tmp_path / "none")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_scenario_new_refuses_a_folder_that_holds_files(tmp_path, capsys):
    dest = tmp_path / "taken"
    dest.mkdir()
    (dest / "notes.txt").write_text("mine")
    assert main(["scenario", "new", str(dest)]) == 2
    assert "not an empty folder" in capsys.readouterr().err
    assert sorted(p.name for p in dest.iterdir()) == ["notes.txt"]
