"""Navigation studies on ideal increments from the truth, at block level (no FMU, no master).

The ideal IMU is the Trajectory block's running integrals θ_b = ∫ω_ib_b dt and
ν_b = ∫f_b dt differenced over each INS interval: the exact increments of an integrating
sensor (:mod:`trajectory_fmu.increments`), an independent truth for the Strapdown. The
functions here drive :class:`nav_fmu.strapdown.StrapdownBlock` (and optionally
:class:`gnss_fmu.gnss.GnssBlock`) on them and compare with the truth; the tests and the
figures of the report use them. Development side only: it imports ``trajectory_fmu``,
which the Strapdown FMU does not bundle.

Run ``python -m nav_fmu.study`` for the whole-mission figures (INS frequency sweep with
the fit E = a/f^b, and the J2-vs-J4 velocity difference at 145 s); it takes minutes.

Public: :func:`ideal_increments`, :func:`truth_at`, :func:`navigate`, :func:`navigate_many`, :class:`Track`, :func:`attitude_error`,
:func:`fit_power_law`, :func:`frequency_sweep`.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from typing import Iterator, Mapping

import numpy as np

from insfmu.physics.attitude import quat_conjugate, quat_multiply, quat_to_rotvec, rotate


def ideal_increments(trajectory: Mapping, t0: float, t1: float, h: float
                     ) -> Iterator[tuple[float, np.ndarray, np.ndarray, dict]]:
    """(t_k, Δθ_k, Δν_k, truth at t_k) for k = 1 … round((t1 − t0)/h); arrays (1, 3).

    The epochs are t_k = t0 + k·h rounded once from the exact decimal values (as the
    master's tick grid does). The increments are the Trajectory block's quadrature of
    ω_ib_b and f_b over each interval (:meth:`trajectory_fmu.increments.RunningIntegrals.steps`,
    the differences of its running integrals θ_b, ν_b), computed in batches of steps;
    a batch ends at every singular knot on the grid (an ignition), so that the next
    batch starts exactly on it and gets the graded quadrature. The truth dict holds
    r_i, v_i, a_i, q_bi, omega_ib_b, domega_ib_b at t_k and the running θ_b, ν_b.

    (Not :meth:`TrajectoryBlock.step`: its look-ahead batches start at the block's
    accumulated time, which can miss a singular knot by one ulp — at 400 Hz the
    stage-1 ignition at 5 s then gets the plain quadrature of a τ^(−1/2) integrand and
    Δν is off by 0.098 m/s.)
    """
    from fractions import Fraction

    from trajectory_fmu.trajectory import TrajectoryBlock

    block = TrajectoryBlock(dict(trajectory), 1)
    integrals = block.integrals
    out = {k: v.copy() for k, v in block.outputs_at_start(t0).items()}
    start, step = Fraction(repr(float(t0))), Fraction(repr(float(h)))
    n = int(round((t1 - t0) / h))
    batch = max(1, 2000 // integrals.points_per_step(h))
    k = 0
    while k < n:
        t_a = float(start + k * step)
        m = min(batch, n - k)
        for knot in block.motion.singular_knots:
            steps_to_knot = (Fraction(repr(float(knot))) - start) / step - k
            if 0 < steps_to_knot < m and steps_to_knot.denominator == 1:
                m = int(steps_to_knot)
        d_theta, d_nu, kinematics, _ = integrals.steps(t_a, h, m)
        for j in range(m):
            out["theta_b"] = out["theta_b"] + d_theta[:, j]
            out["nu_b"] = out["nu_b"] + d_nu[:, j]
            for name, value in kinematics._asdict().items():
                out[name] = value[:, j]
            yield float(start + (k + j + 1) * step), d_theta[:, j], d_nu[:, j], out
        k += m


def truth_at(trajectory: Mapping, t: float) -> dict:
    """The Trajectory outputs at ``t`` (a fresh block)."""
    from trajectory_fmu.trajectory import TrajectoryBlock

    return {k: v.copy() for k, v in TrajectoryBlock(dict(trajectory), 1).outputs_at_start(t).items()}


def attitude_error(q_nav: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Rotation vector [rad], ECI axes, that turns the true body frame into the navigation one.

    q_b′b = q_b′i ⊗ q_ib = q(−ε_b) (b′ is b turned by ε_b, :mod:`insfmu.physics.attitude`), and
    ε_i = C_ib ε_b. Shapes (..., 4) → (..., 3).
    """
    epsilon_b = -quat_to_rotvec(quat_multiply(q_nav, quat_conjugate(q_true)))
    return rotate(quat_conjugate(q_true), epsilon_b)


@dataclass
class Track:
    """What :func:`navigate` recorded: epochs (K,), navigation and truth arrays (K, N, ·)."""

    t: np.ndarray
    nav: dict
    truth: dict

    def position_error(self) -> np.ndarray:
        return self.nav["r_i"] - self.truth["r_i"]

    def velocity_error(self) -> np.ndarray:
        return self.nav["v_i"] - self.truth["v_i"]

    def attitude_error(self) -> np.ndarray:
        return attitude_error(self.nav["q_bi"], self.truth["q_bi"])


KEYS = ("r_i", "v_i", "q_bi", "euler", "last_correction_r", "last_correction_v", "fixes_used",
        "velocity_updates", "fix_latency")


def navigate(trajectory: Mapping, strapdown: Mapping, t0: float, t1: float, h: float,
             gnss: Mapping | None = None, record_every: int = 1, hand_over: bool = True, n_runs: int = 1,
             keys: tuple[str, ...] = KEYS) -> Track:
    """Run the Strapdown on ideal increments over [t0, t1] at the INS interval ``h``.

    Parameters
    ----------
    trajectory, strapdown : mapping
        Parameters of the Trajectory and Strapdown blocks.
    gnss : mapping, optional
        Parameters of a Gnss block fed with the truth at each INS epoch (Gauss-Seidel:
        the truth at t_k, then the Gnss, then the Strapdown); none: no fixes.
    record_every : int
        Record every so many INS epochs (and t0).
    hand_over : bool
        Start the navigation from the truth at t0 (``initial_*`` parameters from the
        trajectory), plus the strapdown's ``initial_*_error`` parameters.
    n_runs : int
        Runs of the Strapdown and Gnss blocks, all on the same truth (per-run values in
        the parameters: arrays of shape (n_runs,)).
    keys : tuple of str
        Strapdown outputs to record.

    The truth arrays of the track have one run; the navigation arrays ``n_runs``.
    """
    return navigate_many(trajectory, {"": (strapdown, gnss)}, t0, t1, h, record_every, hand_over,
                         n_runs, keys)[""]


def navigate_many(trajectory: Mapping, configurations: Mapping[str, tuple[Mapping, Mapping | None]],
                  t0: float, t1: float, h: float, record_every: int = 1, hand_over: bool = True,
                  n_runs: int = 1, keys: tuple[str, ...] = KEYS) -> dict[str, Track]:
    """:func:`navigate` for several (strapdown, gnss) configurations on one truth, in lockstep."""
    from gnss_fmu.gnss import GnssBlock
    from nav_fmu.handover import release_state
    from nav_fmu.strapdown import StrapdownBlock

    initial = release_state(trajectory, t0) if hand_over else {}
    truth0 = truth_at(trajectory, t0)

    def runs(x):
        return np.broadcast_to(x, (n_runs,) + x.shape[1:])

    systems = {}
    for name, (strapdown, gnss) in configurations.items():
        nav = StrapdownBlock({**initial, **strapdown}, n_runs, t0, t1)
        receiver = fix = None
        if gnss is not None:
            receiver = GnssBlock(gnss, n_runs, t0)
            fix = receiver.outputs_at_start(runs(truth0["r_i"]), runs(truth0["v_i"]), t0)
        systems[name] = [nav, receiver, fix, [_copy(nav.outputs_at_start(), keys)]]
    times, truth_rows = [t0], [truth0]
    for k, (t, d_theta, d_nu, truth) in enumerate(ideal_increments(trajectory, t0, t1, h), start=1):
        recording = k % record_every == 0
        for system in systems.values():
            nav, receiver, fix, rows = system
            if receiver is not None:
                fix = system[2] = receiver.step(runs(truth["r_i"]), runs(truth["v_i"]), t, t - h, h)
            out = nav.step(runs(d_theta), runs(d_nu), t, fix)
            if recording:
                rows.append(_copy(out, keys))
        if recording:
            times.append(t)
            truth_rows.append({key: value.copy() for key, value in truth.items()})
    truth_stack = _stack(truth_rows)
    return {name: Track(np.array(times), _stack(rows), truth_stack)
            for name, (_, _, _, rows) in systems.items()}


def _copy(outputs: Mapping, keys) -> dict:
    return {k: np.array(outputs[k]) for k in keys if k in outputs}


def _stack(rows: list[dict]) -> dict:
    return {k: np.stack([row[k] for row in rows]) for k in rows[0]}


def fit_power_law(f: np.ndarray, e: np.ndarray) -> tuple[float, float, float]:
    """(a, b, r²) of the least-squares fit log E = log a − b log f."""
    x, y = np.log(np.asarray(f, float)), np.log(np.asarray(e, float))
    slope, intercept = np.polyfit(x, y, 1)
    residual = y - (slope * x + intercept)
    r2 = 1.0 - np.sum(residual**2) / np.sum((y - y.mean()) ** 2)
    return float(np.exp(intercept)), float(-slope), float(r2)


def frequency_sweep(frequencies, t0: float, t1: float, trajectory: Mapping | None = None,
                    strapdown: Mapping | None = None) -> dict[float, tuple[float, float]]:
    """Final position and velocity error norms [m, m/s] at t1 for each INS frequency [Hz]."""
    trajectory = trajectory or {}
    strapdown = {"hybridisation": "free", "gravity_order": 4, **(strapdown or {})}
    result = {}
    for f in frequencies:
        steps = int(round((t1 - t0) * f))
        track = navigate(trajectory, strapdown, t0, t1, 1.0 / f, record_every=steps, keys=("r_i", "v_i", "q_bi"))
        result[f] = (float(np.linalg.norm(track.position_error()[-1])),
                     float(np.linalg.norm(track.velocity_error()[-1])))
    return result


def main(argv=None) -> None:  # pragma: no cover - the figures of the report
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t0", type=float, default=0.0)
    parser.add_argument("--t1", type=float, default=3390.0)
    parser.add_argument("--frequencies", type=float, nargs="+", default=[50, 100, 200, 400])
    args = parser.parse_args(argv)
    started = time.perf_counter()
    sweep = frequency_sweep(args.frequencies, args.t0, args.t1)
    print(f"ideal sensors, free-inertial, navigation gravity = truth (J4), {args.t0:g}-{args.t1:g} s")
    print(" f [Hz]   |dr| [m]      |dv| [m/s]")
    for f, (dr, dv) in sweep.items():
        print(f"{f:7g}  {dr:12.6g}  {dv:12.6g}")
    f = np.array(list(sweep))
    for label, column in (("position", 0), ("velocity", 1)):
        a, b, r2 = fit_power_law(f, [sweep[x][column] for x in f])
        print(f"{label}: E = {a:.4g} / f^{b:.3f}  (r² = {r2:.4f})")
    j2 = navigate({}, {"hybridisation": "free", "gravity_order": 2}, 0.0, 145.0, 0.01, record_every=14500)
    j4 = navigate({}, {"hybridisation": "free", "gravity_order": 4}, 0.0, 145.0, 0.01, record_every=14500)
    print(f"J2 vs J4 velocity difference at 145 s (100 Hz): "
          f"{1e3 * np.linalg.norm(j2.nav['v_i'][-1] - j4.nav['v_i'][-1]):.3f} mm/s (source: 1.5 mm/s)")
    print(f"({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":  # pragma: no cover
    main()
