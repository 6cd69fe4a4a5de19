"""The Strapdown and Gnss FMUs through the master: Trajectory → (ideal IMU) → Strapdown,
Trajectory → Gnss → Strapdown, against the block-level runs; errors at initialisation.

The ideal IMU is a test FMU (tests/slaves/ideal_imu/ideal_imu_slave.py) that differences
the Trajectory's running integrals θ_b, ν_b over its step: the stand-in for ImuSensor +
SensorCorrection.
"""
import numpy as np
import pytest
from conftest import SLAVES, component, scenario

from insfmu.cosim.master import SimulationError, run
from insfmu.fmi.build import build_all
from nav_fmu.study import navigate_many

INS_STEP = "0.005"
PERFECT_GNSS = {"position_white_sigma": 0.0, "position_markov_sigma": 0.0, "velocity_white_sigma": 0.0,
                "velocity_markov_sigma": 0.0, "latency": 0.1, "outages": ""}


@pytest.fixture(scope="module")
def fmus(product_fmus, tmp_path_factory):
    """The product FMUs' folder, with the IdealImu test FMU built into a folder beside it."""
    ideal = tmp_path_factory.mktemp("ideal_imu")
    build_all(ideal, [SLAVES / "ideal_imu"])
    return product_fmus, ideal


def links(source, destination, names, size=3):
    """``source.name[k] -> destination.name2[k]`` for each (name, name2) pair."""
    pairs = []
    for out, into in names:
        if size is None or out in ("t", "t_imu", "fix_t", "fix_count", "fix_valid"):
            pairs.append(f"{source}.{out} -> {destination}.{into}")
        else:
            pairs += [f"{source}.{out}[{k}] -> {destination}.{into}[{k}]" for k in range(1, size + 1)]
    return pairs


IMU_LINKS = (links("Trajectory", "Imu", [("theta_b", "theta_b"), ("nu_b", "nu_b"), ("t", "t")])
             + links("Imu", "Strapdown", [("dtheta_b", "dtheta_b"), ("dv_b", "dv_b"), ("t_imu", "t_imu")]))
GNSS_LINKS = (links("Trajectory", "Gnss", [("r_i", "r_i"), ("v_i", "v_i"), ("t", "t")])
              + links("Gnss", "Strapdown", [("fix_r_i", "fix_r_i"), ("fix_v_i", "fix_v_i"), ("fix_t", "fix_t"),
                                            ("fix_count", "fix_count"), ("fix_valid", "fix_valid")]))


def columns(result, name, size=3):
    return np.column_stack([result.column(f"{name}[{k}]") for k in range(1, size + 1)])


def chain(fmus, strapdown, gnss=None, stop="4"):
    product, ideal = fmus
    parts = [component(product, "Trajectory", "Trajectory", INS_STEP),
             component(ideal, "Imu", "IdealImu", INS_STEP),
             component(product, "Strapdown", "Strapdown", INS_STEP, strapdown)]
    wiring = list(IMU_LINKS)
    if gnss is not None:
        parts.append(component(product, "Gnss", "Gnss", INS_STEP, gnss))
        wiring += GNSS_LINKS
    return run(scenario(parts, wiring, stop=stop))


def test_strapdown_fmu_on_ideal_increments_matches_the_block(fmus):
    result = chain(fmus, {"hybridisation": "free"})
    assert result.column("Strapdown.t") == pytest.approx(result.time, abs=1e-12)   # the increments' epochs
    block = navigate_many({}, {"": ({"hybridisation": "free"}, None)}, 0.0, 4.0, 0.005, record_every=800)[""]
    r_fmu, r_block = columns(result, "Strapdown.r_i")[-1], block.nav["r_i"][-1, 0]
    assert np.abs(r_fmu - r_block).max() < 1e-6                 # same algorithm, same truth
    q_fmu = columns(result, "Strapdown.q_bi", 4)[-1]
    assert abs(abs(np.dot(q_fmu, block.nav["q_bi"][-1, 0])) - 1) < 1e-12
    truth = columns(result, "Trajectory.r_i")
    assert np.linalg.norm(columns(result, "Strapdown.r_i") - truth, axis=1).max() < 1e-3
    euler = columns(result, "Strapdown.euler")
    assert euler[0] == pytest.approx([0.0, 0.0, np.pi / 4])     # release: body x at 45° in the x-y plane


def test_gnss_fmu_tags_fixes_with_the_truth_epoch_and_releases_them_after_the_latency(fmus):
    product, _ = fmus
    result = run(scenario([component(product, "Trajectory", "Trajectory", INS_STEP),
                           component(product, "Gnss", "Gnss", INS_STEP, PERFECT_GNSS)],
                          links("Trajectory", "Gnss", [("r_i", "r_i"), ("v_i", "v_i"), ("t", "t")]), stop="3.5"))
    count = result.column("Gnss.fix_count")
    rows = np.flatnonzero(np.diff(count)) + 1
    assert list(count[rows]) == [1, 2, 3, 4]                     # epochs 0, 1, 2, 3
    tags = result.column("Gnss.fix_t")[rows]
    assert np.array_equal(tags, [0.0, 1.0, 2.0, 3.0])
    assert result.time[rows] == pytest.approx(tags + 0.1, abs=1e-9)
    truth = columns(result, "Trajectory.r_i")
    at_tag = [int(np.flatnonzero(result.time == tag)[0]) for tag in tags]
    assert np.array_equal(columns(result, "Gnss.fix_r_i")[rows], truth[at_tag])   # perfect GNSS: the truth


def test_hybridised_chain_through_the_master_matches_the_block(fmus):
    strapdown = {"velocity_update": False, "initial_v_error_i[1]": 1.0}
    result = chain(fmus, strapdown, PERFECT_GNSS, stop="6")
    used = result.column("Strapdown.fixes_used")
    assert used[-1] == 6                                         # epochs 0 … 5 s (6 s arrives at 6.1)
    error = np.linalg.norm(columns(result, "Strapdown.r_i") - columns(result, "Trajectory.r_i"), axis=1)
    assert error[result.time > 0.1].max() <= 1.0 * (1.0 + 0.1) + 1e-6
    assert result.column("Strapdown.fix_latency")[-1] == pytest.approx(0.1, abs=1e-9)
    block = navigate_many({}, {"": (strapdown, PERFECT_GNSS)}, 0.0, 6.0, 0.005, record_every=1200)[""]
    assert np.abs(columns(result, "Strapdown.r_i")[-1] - block.nav["r_i"][-1, 0]).max() < 1e-6


def test_bad_configuration_is_reported_at_initialisation(fmus):
    with pytest.raises(SimulationError, match=r"(?s)'Strapdown': fmi2ExitInitializationMode.*"
                                              r"Strapdown.t_velocity_update = nan: give a finite number \(in s\)"):
        chain(fmus, {"t_velocity_update": float("nan")}, stop="2")
    chain(fmus, {}, stop="2")   # t_velocity_update = 137 s past the stop time: not an error
    with pytest.raises(SimulationError, match=r"(?s)'Gnss': fmi2ExitInitializationMode.*latency=1.5 s"):
        chain(fmus, {"hybridisation": "free"}, {**PERFECT_GNSS, "latency": 1.5}, stop="2")


def test_an_unconnected_imu_epoch_is_the_strapdowns_own_clock(fmus):
    """t_imu not connected (NaN, its start value): the Strapdown navigates on its zero
    increments at its own steps, a free fall from the release state."""
    product, _ = fmus
    result = run(scenario([component(product, "Strapdown", "Strapdown", INS_STEP, {"hybridisation": "free"})],
                          stop="1"))
    assert result.column("Strapdown.t")[-1] == pytest.approx(1.0, abs=1e-12)
    v = columns(result, "Strapdown.v_i")
    assert np.linalg.norm(v[-1] - v[0]) == pytest.approx(9.8, rel=0.01)   # 1 s of gravity alone