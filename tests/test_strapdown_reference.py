"""The Strapdown's step kernel against its numpy reference (nav_fmu/strapdown_reference.py).

Both integrate the same increments from the same hand-over state, for every coning order,
both gravity orders, one and three runs, rate windows of 1 and 10 intervals, a motion
with tiny rotations (the kernel's series branch of q(φ)) and one with a short first
interval. Tolerance: the kernel sums in another order (scalar cross products, its own
rotation quaternion, its own Euler formula), so the two differ by rounding: over these
400 intervals at most 4e-16 relative on the velocity, 3e-16 rad on the Euler angles (the
position agrees to the bit); asserted: 1e-14 relative on the position and velocity,
1e-14 absolute on the unit quaternion, the Euler angles and the per-interval outputs."""
import itertools

import numpy as np
import pytest

from nav_fmu.coning import CONING_ORDERS
from nav_fmu.strapdown import StrapdownBlock
from nav_fmu.strapdown_reference import StrapdownReference

H = 0.005
R0 = [6378137.0 + 12000.0, 1000.0, -2000.0]
V0 = [10.0, 230.0, -5.0]


def _increments(motion: str, n_runs: int, intervals: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(intervals, N, 3) angle [rad] and velocity [m/s] increments of 5 ms: a coning
    motion with a thrust and a drawn part, or one whose rotations are below 1e-4 rad."""
    rng = np.random.default_rng(seed)
    t = (np.arange(intervals) + 0.5)[:, None, None] * H
    phase = rng.uniform(0, 2 * np.pi, (1, n_runs, 1))
    scale = 1e-3 if motion == "coning" else 2e-6
    t = t + 0 * phase
    d_theta = scale * np.concatenate([np.full_like(t, 0.2), np.sin(40 * t + phase), np.cos(40 * t + phase)], -1)
    d_theta = d_theta + scale * 0.1 * rng.standard_normal((intervals, n_runs, 3))
    d_nu = H * np.array([25.0, 0.3, -0.2]) + 0.05 * np.sin(30 * t + phase) + 1e-3 * rng.standard_normal(
        (intervals, n_runs, 3))
    return d_theta, d_nu


def _parameters(order: str, gravity_order: int, window: int) -> dict:
    values = {"hybridisation": "free", "coning": order, "gravity_order": gravity_order, "rate_window": window,
              "initial_attitude_error_b[1]": 1e-3, "initial_attitude_error_b[3]": -2e-3}
    values.update({f"initial_r_i[{k + 1}]": x for k, x in enumerate(R0)})
    values.update({f"initial_v_i[{k + 1}]": x for k, x in enumerate(V0)})
    return values


CASES = list(itertools.product(CONING_ORDERS, (2, 4), (1, 3), (1, 10), ("coning", "tiny"))) + [
    ("savage", 2, 3, window, motion, True) for window in (1, 10) for motion in ("coning", "tiny")]


@pytest.mark.parametrize("order, gravity_order, n_runs, window, motion, extrapolate",
                         [case if len(case) == 6 else (*case, False) for case in CASES])
def test_the_step_kernel_integrates_what_the_reference_says(order, gravity_order, n_runs, window, motion,
                                                            extrapolate):
    d_theta, d_nu = _increments(motion, n_runs, 400, seed=len(order) + n_runs + window)
    block = StrapdownBlock({**_parameters(order, gravity_order, window), "rate_extrapolation": extrapolate},
                           n_runs)
    reference = StrapdownReference(block)
    epochs = H * np.arange(1, 401) - (0.002 if motion == "tiny" else 0.0)   # "tiny": a 3 ms first sample
    for k, epoch in enumerate(epochs):
        out = block.step(d_theta[k], d_nu[k], epoch)
        expected = reference.step(d_theta[k], d_nu[k], epoch - (epochs[k - 1] if k else 0.0))
    for name in ("r_i", "v_i"):
        assert np.allclose(out[name], expected[name], rtol=1e-14, atol=0), name
    for name in ("q_bi", "euler", "dv_i", "phi_b", "a_i", "omega_ib_b"):
        assert np.allclose(out[name], expected[name], rtol=0, atol=1e-14), name
    assert np.array_equal(out["loop_iterations"], expected["loop_iterations"])


def test_the_comparison_sees_a_changed_term():
    """A reference without the sculling terms differs from the kernel beyond the tolerance
    (so the test above would catch a missing term)."""
    import nav_fmu.strapdown_reference as model

    d_theta, d_nu = _increments("coning", 1, 400, seed=1)
    block = StrapdownBlock(_parameters("2-sample", 2, 1), 1)
    reference = StrapdownReference(block)
    plain = lambda d_theta, d_nu, theta_lags, nu_lags, order: d_nu + 0.5 * model.cross(d_theta, d_nu)  # noqa: E731
    original, model.body_velocity_increment = model.body_velocity_increment, plain
    try:
        for k in range(400):
            out = block.step(d_theta[k], d_nu[k], H * (k + 1))
            expected = reference.step(d_theta[k], d_nu[k], H)
    finally:
        model.body_velocity_increment = original
    assert not np.allclose(out["v_i"], expected["v_i"], rtol=1e-14, atol=0)
