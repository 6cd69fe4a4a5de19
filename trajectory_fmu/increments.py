"""Running integrals of the body rate and the specific force: θ_b = ∫ω_ib_b dt, ν_b = ∫f_b dt.

An integrating sensor (rate-integrating gyro, velocity-increment accelerometer) outputs
the change of these integrals over its sample interval, so with θ_b and ν_b at the
interval ends the sensor model is exact at any rate (DESIGN §2, issue 3).

A step [t0, t1] is cut into pieces at most ``max_interval`` long, so that the accuracy
does not depend on the master's step, and is integrated by one of two rules:

* *regular* steps, where the integrand is smooth at the scale of a piece, by the
  Gauss-Lobatto rule of ``lobatto_nodes`` points per piece (exact for polynomials of
  degree 2n − 3; Abramowitz & Stegun 25.4.32). Its end nodes are the pieces' ends, so
  a step shares them with its neighbours and with the state output at its end: n − 1
  evaluations of the motion per piece, against n + 1 per step for Gauss-Legendre. With
  5 points (degree 7), the default, the Aldebaran mission at 200 Hz matches 16
  Gauss-Legendre points to 6.7e-16 m/s in Δν and 1.4e-16 rad in Δθ per step (4 points
  do too there, but lose 1.1e-13 rad a step on the 3 Hz coning of the tests at 100 Hz);
* the other steps, and every step when ``lobatto_nodes`` is 0, by Gauss-Legendre of
  ``n_nodes`` points per piece (degree 2n − 1; A&S 25.4.29) on pieces that

  * end at every knot of the motion inside the step (phase boundaries, ramp ends),
    where derivatives jump and a polynomial model would lose its order;
  * after a *singular* knot (ignition of a powered phase whose thrust law has an
    exponent x < 1, so that f_b ~ τ^(x−1)) use the substitution τ = δ s^m, m = 10:
    the integrand f(δ s^m) m δ s^(m−1) is then a polynomial in s for exponents with
    one decimal (the source's x = 0.5 and y = 0.9).

  A step is not regular when a knot lies inside it, when it starts on a knot (the
  motion's state at a knot is the left limit, which the integrand after it need not
  have), or when it starts less than :data:`SINGULAR_WINDOW` pieces after a singular
  knot: there τ^(−1/2) still varies at the scale of a piece, and the Lobatto error,
  about 1e-4 h^(1/2) k^(−6.5) after k pieces of width h, is 1e-5 m/s on the first step
  and below rounding from k = 100 on.

A shock (velocity step Δv_i at t_s, state at t_s before it) adds C_bi(t_s) Δv_i to ν_b
in the step with t0 ≤ t_s < t1; the attitude is continuous at t_s.

Speed: numpy's cost is per call, not per point (an evaluation of 9 points costs about
as much as one of 900), so :meth:`RunningIntegrals.steps` integrates m consecutive
equal steps with one evaluation of the motion; the block serves the master's steps from
it (the truth has no inputs, so looking ahead is exact). What is done per step or per
point, the steps' classification and their quadrature sums, is in kernels
(:func:`classify_steps`, :func:`template_sums`), in numpy's order of operations.

Public: :class:`RunningIntegrals` (methods ``step``, ``steps``), :func:`gauss_lobatto`,
:data:`SINGULAR_GRADING`, :data:`SINGULAR_WINDOW`; kernels :func:`classify_steps`, :func:`template_sums`,
:func:`near_kernel`, :func:`near_knot`.
"""
from __future__ import annotations

import numpy as np

from insfmu.numerics.jit import kernel
from insfmu.physics.attitude import rotate
from trajectory_fmu.motions import Kinematics, Motion, specific_force_b

#: exponent m of the graded substitution τ = δ s^m after a singular knot
SINGULAR_GRADING = 10
#: relative distance under which a step start counts as on a knot
KNOT_TOLERANCE = 1e-12
#: pieces of ``max_interval`` after a singular knot over which steps take Gauss-Legendre
SINGULAR_WINDOW = 100


def gauss_lobatto(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the n-point Gauss-Lobatto rule on [0, 1]: the ends and the
    roots of P′_(n−1) mapped from [−1, 1], weights 2/(n(n−1) P_(n−1)(x)²) halved
    (A&S 25.4.32)."""
    if n < 2:
        raise ValueError(f"a Gauss-Lobatto rule needs at least 2 points, got {n}")
    legendre = np.polynomial.legendre.Legendre.basis(n - 1)
    x = np.concatenate([[-1.0], np.sort(legendre.deriv().roots().real), [1.0]])
    return 0.5 * (x + 1), 1.0 / (n * (n - 1) * legendre(x) ** 2)


class RunningIntegrals:
    """Increments of ∫ω_ib_b dt and ∫f_b dt of a motion over steps common to all runs.

    Parameters
    ----------
    motion : Motion
    gravity_order : int
        Order of the truth gravity in f_b (:func:`insfmu.physics.earth.gravity_i`).
    n_nodes : int
        Gauss-Legendre points per piece.
    max_interval : float
        Longest piece [s].
    lobatto_nodes : int
        Gauss-Lobatto points per piece of the regular steps; 0: Gauss-Legendre there too.
    """

    def __init__(self, motion: Motion, gravity_order: int, n_nodes: int, max_interval: float,
                 lobatto_nodes: int = 0):
        if n_nodes < 1:
            raise ValueError(f"quadrature_nodes must be at least 1, got {n_nodes}")
        if not max_interval > 0:
            raise ValueError(f"quadrature_max_interval must be positive, got {max_interval}")
        if lobatto_nodes < 0 or lobatto_nodes == 1:
            raise ValueError(f"quadrature_lobatto_nodes must be 0 (Gauss-Legendre on every step) "
                             f"or at least 2, got {lobatto_nodes}")
        self.lobatto = gauss_lobatto(lobatto_nodes) if lobatto_nodes else None
        self.motion = motion
        self.gravity_order = gravity_order
        self.max_interval = max_interval
        nodes, weights = np.polynomial.legendre.leggauss(n_nodes)
        self.nodes, self.weights = 0.5 * (nodes + 1), 0.5 * weights   # on [0, 1]
        s = self.nodes
        self.graded_nodes = s**SINGULAR_GRADING
        self.graded_weights = self.weights * SINGULAR_GRADING * s ** (SINGULAR_GRADING - 1)
        self._templates: dict[float, tuple] = {}   # h → the templates of steps (:meth:`_step_templates`)

    def _quadrature_points(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Times and weights of the pieces of [t0, t1] (1-D arrays)."""
        knots = self.motion.knots
        inner = knots[(knots > t0) & (knots < t1)]
        bounds = np.concatenate([[t0], inner, [t1]])
        times, weights = [], []
        for a, b in zip(bounds[:-1], bounds[1:]):
            pieces = int(np.ceil((b - a) / self.max_interval - 1e-9))
            edges = np.linspace(a, b, max(pieces, 1) + 1)
            starts, widths = edges[:-1], np.diff(edges)
            nodes = np.broadcast_to(self.nodes, (len(starts), len(self.nodes))).copy()
            w = np.broadcast_to(self.weights, nodes.shape).copy()
            if self._after_singular_knot(np.array([a]))[0]:
                nodes[0], w[0] = self.graded_nodes, self.graded_weights
            times.append(starts[:, None] + widths[:, None] * nodes)
            weights.append(widths[:, None] * w)
        return np.concatenate(times, axis=None), np.concatenate(weights, axis=None)

    def _after_singular_knot(self, starts: np.ndarray, window: float = 0.0) -> np.ndarray:
        """Which ``starts`` sit on a singular knot (``window`` 0) or less than ``window``
        after one, to within the rounding of a time accumulated from steps (a start one
        ulp after an ignition must still get the graded nodes: plain Gauss-Legendre on
        τ^(−1/2) loses 0.1 m/s there)."""
        return _near(starts, self.motion.singular_knots, window)

    def points_per_step(self, h: float) -> int:
        """Evaluations of the motion per regular step of length ``h``, the end counted
        once (with Gauss-Lobatto it is the next step's start)."""
        pieces = max(int(np.ceil(h / self.max_interval - 1e-9)), 1)
        return pieces * (len(self.nodes) if self.lobatto is None else len(self.lobatto[0]) - 1)

    def _template(self, h: float, nodes: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        """A regular step of length ``h`` on [0, 1] by the rule ``nodes``, ``weights`` on
        each of its pieces: the nodes strictly inside the step and their weights, and the
        weights of its start and end nodes (0 for a rule without end nodes)."""
        pieces = max(int(np.ceil(h / self.max_interval - 1e-9)), 1)
        edges = np.linspace(0.0, 1.0, pieces + 1)
        widths = np.diff(edges)[:, None]
        if nodes[0] != 0.0:
            return (edges[:-1, None] + widths * nodes).ravel(), (widths * weights).ravel(), 0.0, 0.0
        inner = edges[:-1, None] + widths * nodes[1:-1]
        # a piece's end node is the next piece's start node: one node with both weights
        joints = widths[:-1, 0] * weights[-1] + widths[1:, 0] * weights[0]
        nodes_inside = np.concatenate([inner, edges[1:, None]], axis=1).ravel()[:-1]
        weights_inside = np.concatenate([widths * weights[1:-1], np.append(joints, 0.0)[:, None]], axis=1).ravel()[:-1]
        return nodes_inside, weights_inside, float(widths[0, 0] * weights[0]), float(widths[-1, 0] * weights[-1])

    def _step_templates(self, h: float) -> tuple[tuple, tuple | None]:
        """The templates (:meth:`_template`) of a step of length ``h`` by Gauss-Legendre and
        by Gauss-Lobatto (None without it), computed once for each ``h``."""
        if h not in self._templates:
            self._templates[h] = (self._template(h, self.nodes, self.weights),
                                  None if self.lobatto is None else self._template(h, *self.lobatto))
        return self._templates[h]

    def steps(self, t0: float, h: float, m: int) -> tuple[np.ndarray, np.ndarray, Kinematics, np.ndarray]:
        """:meth:`step` for the m steps [t0 + k h, t0 + (k+1) h], k = 0 … m−1, at once:
        (Δθ_b, Δν_b) each (N, m, 3), the kinematics and f_b at the m step ends (N, m, …).

        Steps without a knot inside and not starting on a singular knot have the same
        pieces as every other, so their nodes are one template shifted: Gauss-Lobatto's
        on the regular steps, whose end nodes are the step ends evaluated for the outputs
        (the first step's start once more), Gauss-Legendre's on the others; the steps with
        a knot inside or starting on a singular knot take the pieces of
        :meth:`_quadrature_points`.
        """
        n = self.motion.n_runs
        starts = t0 + h * np.arange(m)
        ends = t0 + h * np.arange(1, m + 1)
        irregular, regular = np.empty(m, dtype=bool), np.empty(m, dtype=bool)
        classify_steps(starts, ends, self.motion.knots, self.motion.singular_knots,
                       SINGULAR_WINDOW * self.max_interval, self.lobatto is not None, irregular, regular)
        gauss_template, lobatto_template = self._step_templates(h)
        groups = [(np.flatnonzero(~irregular & ~regular), gauss_template)]
        if lobatto_template is not None:
            groups.append((np.flatnonzero(regular), lobatto_template))
        others = [self._quadrature_points(starts[k], ends[k]) for k in np.flatnonzero(irregular)]
        times = np.concatenate([*[(starts[k, None] + h * rule[0]).ravel() for k, rule in groups],
                                *[t for t, _ in others], ends, [t0]])
        kinematics = self.motion.evaluate(np.broadcast_to(times, (n, len(times))))
        f_b = specific_force_b(kinematics, self.gravity_order)
        first_end = len(times) - m - 1
        d_theta, d_nu = np.empty((n, m, 3)), np.empty((n, m, 3))
        used = 0
        for k, (nodes, weights, w_start, w_end) in groups:
            for d, y in ((d_theta, kinematics.omega_ib_b), (d_nu, f_b)):
                template_sums(d, y, k, used, weights, h, w_start, w_end, first_end)
            used += len(k) * len(nodes)
        for k, (t, w) in zip(np.flatnonzero(irregular), others):
            d_theta[:, k] = np.einsum("k,nkj->nj", w, kinematics.omega_ib_b[:, used:used + len(t)])
            d_nu[:, k] = np.einsum("k,nkj->nj", w, f_b[:, used:used + len(t)])
            used += len(t)
        for shock in self.motion.shocks:
            if not ((shock.t >= starts[0]) & (shock.t < ends[-1])).any():  # the steps cover [starts[0], ends[-1])
                continue
            inside = (shock.t[:, None] >= starts) & (shock.t[:, None] < ends)  # (N, m)
            if np.any(inside):
                dv_b = rotate(self.motion.evaluate(shock.t).q_bi, shock.dv_i)
                d_nu += np.where(inside[..., None], dv_b[:, None], 0.0)
        return (d_theta, d_nu, Kinematics(*(x[:, first_end:first_end + m] for x in kinematics)),
                f_b[:, first_end:first_end + m])

    def step(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, Kinematics, np.ndarray]:
        """(Δθ_b, Δν_b) over [t0, t1], each (N, 3), and the kinematics and f_b at t1.

        The end state comes from the same evaluation as the quadrature nodes.
        """
        n = self.motion.n_runs
        times, weights = self._quadrature_points(t0, t1)
        kinematics = self.motion.evaluate(np.broadcast_to(np.append(times, t1), (n, len(times) + 1)))
        f_b = specific_force_b(kinematics, self.gravity_order)
        d_theta = np.einsum("k,nkj->nj", weights, kinematics.omega_ib_b[:, :-1])
        d_nu = np.einsum("k,nkj->nj", weights, f_b[:, :-1])
        for shock in self.motion.shocks:
            inside = (shock.t >= t0) & (shock.t < t1)
            if np.any(inside):
                q_bi = self.motion.evaluate(shock.t).q_bi
                d_nu = d_nu + np.where(inside[:, None], rotate(q_bi, shock.dv_i), 0.0)
        return d_theta, d_nu, Kinematics(*(x[:, -1] for x in kinematics)), f_b[:, -1]


@kernel
def template_sums(d, y, steps, first, weights, h, w_start, w_end, first_end):
    """The quadrature sums of the steps ``steps`` that share one template
    (:meth:`RunningIntegrals._template`): for the i-th, whose inner nodes are the points
    first + i q … first + i q + q − 1 of ``y`` (N, points, 3) (q = len(weights)),

        d[:, steps[i]] = h Σ_j w_j y_j  (+ h (w_start y_start + w_end y_end) if w_start ≠ 0),

    the sum from 0 node after node (numpy's ``einsum``), the step's end the point
    first_end + steps[i] and its start the previous step's end (step 0's: the last point, t0)."""
    q = weights.shape[0]
    last = y.shape[1] - 1
    for n in range(y.shape[0]):
        for i in range(steps.shape[0]):
            k = steps[i]
            end = first_end + k
            start = end - 1 if k > 0 else last
            for c in range(3):
                total = 0.0
                for j in range(q):
                    total += weights[j] * y[n, first + i * q + j, c]
                value = h * total
                if w_start != 0.0:
                    value = value + h * (w_start * y[n, start, c] + w_end * y[n, end, c])
                d[n, k, c] = value


def _near(starts: np.ndarray, knots: np.ndarray, window: float = 0.0) -> np.ndarray:
    """Which ``starts`` lie in [knot − tolerance, knot + max(window, tolerance)] of one of
    the ``knots``, the tolerance :data:`KNOT_TOLERANCE` relative (rounding of a time
    accumulated from steps); strictly before knot + window when ``window`` is positive
    (the kernel :func:`near_kernel`)."""
    near = np.zeros(starts.shape, dtype=bool)
    if len(knots):
        near_kernel(np.ascontiguousarray(starts, dtype=float), np.ascontiguousarray(knots, dtype=float),
                    float(window), near)
    return near


@kernel
def near_kernel(starts, knots, window, near):
    """near[i] ← whether starts[i] is near one of the ``knots`` (:func:`_near`)."""
    for i in range(starts.shape[0]):
        near[i] = near_knot(starts[i], knots, window)


@kernel
def near_knot(start, knots, window):
    """Whether ``start`` is near one of the ``knots`` (:func:`_near`)."""
    tolerance = KNOT_TOLERANCE * max(1.0, abs(start))
    for knot in knots:
        after = start - knot
        reach = after < window if window > 0 else after <= tolerance
        if after >= -tolerance and reach:
            return True
    return False


@kernel
def classify_steps(starts, ends, knots, singular_knots, window, lobatto, irregular, regular):
    """Which steps [starts[i], ends[i]] are irregular (a knot strictly inside, or the start
    on a singular knot: :meth:`RunningIntegrals._quadrature_points`) and, with ``lobatto``,
    which of the others are regular (the start neither on a knot nor less than ``window``
    after a singular knot: Gauss-Lobatto); the ``knots`` sorted. See :meth:`RunningIntegrals.steps`."""
    for i in range(starts.shape[0]):
        inside = False
        for knot in knots:
            if starts[i] < knot < ends[i]:
                inside = True
                break
        irregular[i] = inside or near_knot(starts[i], singular_knots, 0.0)
        regular[i] = lobatto and not (irregular[i] or near_knot(starts[i], knots, 0.0)
                                      or near_knot(starts[i], singular_knots, window))
