"""Uncoupled GNSS hybridisation (nav_fmu.hybridisation) on the Aldebaran ascent with exact
increments: position resets bound the error, the latency effect, the modified update's
over-correction, velocity updates after t_v; and the mechanics of the fix handling.

The error source is a hand-over velocity error of 1 m/s (the source's table 11 case);
the GNSS is perfect unless said otherwise (the source's 6.5.4 set it so).
"""
import numpy as np
import pytest

from nav_fmu.hybridisation import Fix, History, Hybridisation
from nav_fmu.study import navigate_many

H = 0.02                        # s: INS at 50 Hz (the hybridisation does not depend on it)
T_FIX, LATENCY = 1.0, 0.1
T_V = 137.0
VELOCITY_ERROR = np.array([0.6, 0.8, 0.0])      # m/s, |δv| = 1
IDENTITY = np.array([[1.0, 0.0, 0.0, 0.0]])       # a run's attitude in the history entries
PERFECT_GNSS = {"position_white_sigma": 0.0, "position_markov_sigma": 0.0, "velocity_white_sigma": 0.0,
                "velocity_markov_sigma": 0.0, "latency": LATENCY, "fix_interval": T_FIX}
HANDOVER = {f"initial_v_error_i[{k}]": float(VELOCITY_ERROR[k - 1]) for k in (1, 2, 3)}
CASES = {
    "free": {"hybridisation": "free"},
    "position": {"hybridisation": "position", "velocity_update": False},
    "position+velocity": {"hybridisation": "position"},                 # the default: 1 + 3
    "modified+velocity": {"hybridisation": "modified"},
}


@pytest.fixture(scope="module")
def ascent():
    return navigate_many({}, {name: ({**HANDOVER, **case}, PERFECT_GNSS) for name, case in CASES.items()},
                         0.0, 170.0, H)


def _norm(x):
    return np.linalg.norm(x[:, 0], axis=-1)


def _update_ratios(track):
    """ρ per update: the correction applied at the update time, along the one needed
    there (the error just before it, extrapolated over the step), over the needed one;
    1 is exact, below 1 under-corrects, above 1 over-corrects. Returns (epochs, ρ, velocity
    update there)."""
    error = track.position_error()[:, 0]
    used = track.nav["fixes_used"][:, 0]
    velocity_updates = track.nav["velocity_updates"][:, 0]
    rows = np.flatnonzero(np.diff(used)) + 1
    rows = rows[rows >= 2]
    before = 2 * error[rows - 1] - error[rows - 2]
    rho = 1 - np.sum(error[rows] * before, axis=-1) / np.sum(before * before, axis=-1)
    return track.t[rows], rho, velocity_updates[rows] != velocity_updates[rows - 1]


def test_free_inertial_mode_ignores_the_fixes(ascent):
    track = ascent["free"]
    assert track.nav["fixes_used"].max() == 0
    assert _norm(track.position_error())[-1] == pytest.approx(170.0, rel=0.05)   # ≈ |δv| t


def test_position_update_bounds_the_error_by_the_drift_over_a_fix_interval_plus_latency(ascent):
    """After the first fix (epoch 35 s, end of the outage) the error never exceeds the INS
    drift over one fix interval plus the latency, |δv| (T + L)."""
    track = ascent["position"]
    error = _norm(track.position_error())
    after = track.t >= 35.0 + LATENCY
    speed_error = _norm(track.velocity_error())[after].max()
    assert error[after].max() <= speed_error * (T_FIX + LATENCY) * 1.01
    assert error[after].max() > 0.95 * speed_error * (T_FIX + LATENCY)     # and it is reached
    assert error[track.t < 35.0].max() > 30.0                               # the outage, free


def test_position_update_leaves_the_latency_effect(ascent):
    """Correcting at the fix epoch leaves the error grown over the latency: ρ = T/(T + L)."""
    _, rho, _ = _update_ratios(ascent["position"])
    assert np.median(rho) == pytest.approx(T_FIX / (T_FIX + LATENCY), rel=0.01)
    error = _norm(ascent["position"].position_error())
    used = ascent["position"].nav["fixes_used"][:, 0]
    just_after = np.flatnonzero(np.diff(used)) + 1
    assert np.median(error[just_after[1:]]) == pytest.approx(1.0 * LATENCY, rel=0.05)


def test_modified_update_over_corrects():
    """The extrapolation y·L/(t_m − t_u′) is exact while the error grows at a constant rate
    (ρ = 1), but over-corrects when the rate drops after the last update: at the velocity
    updates (ρ = 1 + L/(T − L)), and on GNSS noise, which it amplifies — the source found
    it over-corrects and kept the simple update."""
    noisy = {**PERFECT_GNSS, "position_white_sigma": 0.5, "seed": 3}
    tracks = navigate_many({}, {"position": ({**HANDOVER, **CASES["position+velocity"]}, PERFECT_GNSS),
                                "modified": ({**HANDOVER, **CASES["modified+velocity"]}, PERFECT_GNSS),
                                "position, noisy": ({**HANDOVER, **CASES["position"]}, noisy),
                                "modified, noisy": ({**HANDOVER, "hybridisation": "modified",
                                                     "velocity_update": False}, noisy)},
                           40.0, 150.0, H, n_runs=3)         # hand-over at 40 s: no outage
    t, rho, at_velocity_update = _update_ratios(tracks["modified"])
    steady = (t > 45) & (t < T_V)
    assert np.median(rho[steady]) == pytest.approx(1.0, abs=0.01)
    first_velocity_update = np.flatnonzero(at_velocity_update)[0]
    assert rho[first_velocity_update] == pytest.approx(1 + LATENCY / (T_FIX - LATENCY), rel=0.02)
    _, rho_simple, at_update_simple = _update_ratios(tracks["position"])
    assert rho_simple[np.flatnonzero(at_update_simple)[0]] == pytest.approx(1.0, abs=0.01)
    late = tracks["position, noisy"].t > 45

    def rms(track):
        return np.sqrt(np.mean(np.sum(track.position_error()[late] ** 2, axis=-1)))

    assert rms(tracks["modified, noisy"]) > 1.02 * rms(tracks["position, noisy"])


def test_velocity_updates_reduce_the_velocity_error_after_t_v(ascent):
    default, position_only = ascent["position+velocity"], ascent["position"]
    speed_error = _norm(default.velocity_error())
    before, after = (default.t > 40) & (default.t < T_V), default.t > T_V + 8
    assert speed_error[before].min() > 0.95                                # untouched until t_v
    assert speed_error[after].max() < 1e-2 * speed_error[before].mean()
    assert _norm(position_only.velocity_error())[after].min() > 0.95
    updates = default.nav["velocity_updates"][:, 0]
    first = np.flatnonzero(updates)[0]
    assert default.t[first] == pytest.approx(T_V + 3 * T_FIX + LATENCY)   # 4 fixes of epoch ≥ t_v
    assert updates[-1] == 33 // 4          # fixes of epoch 137 … 169 s arrived by 170 s: 8 updates
    assert _norm(default.position_error())[after].max() < 0.05


# -- mechanics, on a synthetic history (constant velocity, no gravity) ----------------------------
V = np.array([[100.0, -20.0, 5.0]])


def _straight_line(epochs, offset):
    """History of an INS moving at V from the origin, with a constant position error."""
    def repropagate(history, slots):
        for before, entry in zip(slots[:-1], slots[1:]):
            history.r[entry] = history.r[before] + history.v[before] * (history.t[entry] - history.t[before])
            history.v[entry], history.g[entry] = history.v[before], history.g[before]

    history = History(len(epochs) + 1, 1)
    for t in epochs:
        history.push(t, V * t + offset, V.copy(), np.zeros((1, 3)), np.zeros((1, 3)), IDENTITY)
    hybridisation = Hybridisation("position", False, 0.0, 4, 1, epochs[0], repropagate, lambda r: np.zeros_like(r))
    return history, hybridisation


def test_a_fix_between_ins_epochs_is_taken_at_its_epoch():
    epochs = np.arange(0, 11) * 0.1
    offset = np.array([[3.0, -4.0, 1.0]])
    history, hybridisation = _straight_line(epochs, offset)
    hybridisation.receive(Fix(0.537, 0.537, V * 0.537, V.copy(), np.array([True])))
    assert hybridisation.update(history, epochs[-1])
    slots = history.slots()
    corrected = history.t[slots] >= 0.537
    errors = history.r[slots] - V * history.t[slots][:, None, None]
    assert np.abs(errors[corrected]).max() < 1e-9          # reset at the epoch, re-propagated
    assert np.allclose(errors[~corrected], offset)          # the past is left as it was
    assert np.allclose(hybridisation.last_correction_r, -offset)
    assert hybridisation.last_latency[0] == pytest.approx(1.0 - 0.537)


def test_a_fix_ahead_of_the_ins_waits_and_an_invalid_fix_is_ignored():
    epochs = np.arange(0, 6) * 0.1
    history, hybridisation = _straight_line(epochs, np.array([[1.0, 0.0, 0.0]]))
    hybridisation.receive(Fix(0.7, 0.7, V * 0.7, V.copy(), np.array([True])))
    assert not hybridisation.update(history, epochs[-1])    # the INS is at 0.5 s
    hybridisation.receive(Fix(0.3, 0.3, V * 0.3, V.copy(), np.array([False])))
    assert hybridisation.pending and len(hybridisation.pending) == 1
    history.push(0.6, V * 0.6 + 1.0, V.copy(), np.zeros((1, 3)), np.zeros((1, 3)), IDENTITY)
    history.push(0.7, V * 0.7 + 1.0, V.copy(), np.zeros((1, 3)), np.zeros((1, 3)), IDENTITY)
    assert hybridisation.update(history, 0.7)
    assert hybridisation.fixes_used[0] == 1


def test_a_fix_older_than_the_history_is_an_error_naming_history_duration():
    epochs = np.arange(0, 6) * 0.1
    history, hybridisation = _straight_line(epochs, np.zeros((1, 3)))
    for t in np.arange(6, 20) * 0.1:                      # the ring keeps the last 7 epochs
        history.push(t, V * t, V.copy(), np.zeros((1, 3)), np.zeros((1, 3)), IDENTITY)
    hybridisation.receive(Fix(0.2, 0.2, V * 0.2, V.copy(), np.array([True])))
    with pytest.raises(ValueError, match=r"older than the navigation history.*history_duration"):
        hybridisation.update(history, 1.9)


def test_history_entries_are_rows_of_one_table_the_views_share():
    history = History(3, 2)
    r, v, g, dv = (np.arange(6.0).reshape(2, 3) + offset for offset in (10, 20, 30, 40))
    q = np.arange(8.0).reshape(2, 4) + 50
    history.push(0.5, r, v, g, dv, q)
    row = history.table[history.head]
    assert row[0] == 0.5 and history.t[history.head] == 0.5
    assert np.array_equal(row[1:].reshape(2, 16), np.concatenate([r, v, g, dv, q], axis=1))  # each run's entry
    assert np.shares_memory(history.data, history.table) and np.shares_memory(history.t, history.table)
