"""solve_dde against exact answers where a step-size or error-norm change would show.

References: the breakpoint set of two constant delays enumerated by hand (sums of the delays),
the exact solution of y' = -y(t - 1) - y(t - 1.5) by the method of steps on polynomials, SciPy's
own ``select_initial_step``, exact mode solutions ``exp(lambda t)`` of linear DDEs (lambda a
characteristic root, so history and solution are one analytic function), and the invariant that a
batch of identical traces takes the steps of one run.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate._ivp.common import select_initial_step
from scipy.integrate._ivp.rk import RK45

from dobc_control.dde import solve_dde


def two_delay_exact(t: np.ndarray) -> np.ndarray:
    """y' = -y(t - 1) - y(t - 1.5), y = 1 on t <= 0, by the method of steps: on each half unit
    [k/2, (k+1)/2] both delayed arguments fall two and three half units back."""
    t = np.asarray(t, dtype=float)
    pieces: list[Polynomial] = []  # piece k in the local variable u = t - k/2 in [0, 1/2]
    k_max = int(np.max(t) // 0.5) + 1

    def piece(j: int) -> Polynomial:
        return Polynomial([1.0]) if j < 0 else pieces[j]

    start = 1.0
    for k in range(k_max + 1):
        slope = -(piece(k - 2) + piece(k - 3))
        pieces.append(start + slope.integ())
        start = pieces[k](0.5)
    k = np.minimum((t // 0.5).astype(int), k_max)
    return np.array([pieces[j](ti - 0.5 * j) for j, ti in zip(k, t, strict=True)])


def two_delay_fun(t, y, yd):
    return -yd[0] - yd[1]


def test_breakpoints_of_two_constant_delays():
    # The jump of y' at t0 = 0 (order 1) reaches a + 1.5 b after a + b >= 1 delays, with order
    # 1 + (a + b) at the fewest delays; RK45 propagates up to order 5.
    tf, top = 4.0, 5
    expected: dict[float, int] = {}
    for a, b in itertools.product(range(top), repeat=2):
        if 1 <= a + b <= top - 1 and 0 < a + 1.5 * b < tf:
            t = a + 1.5 * b
            expected[t] = min(expected.get(t, top), 1 + a + b)
    times = sorted(expected)
    assert times == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
    sol = solve_dde(two_delay_fun, (0.0, tf), [1.0], [1.0, 1.5], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(sol.breakpoints, times, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sol.breakpoint_orders, [expected[t] for t in times])
    # the steps land on them, and the solution is exact to the tolerance
    assert all(np.min(np.abs(sol.t - b)) < 1e-12 for b in times)
    assert np.max(np.abs(sol.y[0] - two_delay_exact(sol.t))) < 20 * 1e-8


def test_first_step_is_scipys_on_an_ode():
    # A delay beyond the span (and a right-hand side that ignores it) makes the DDE an ODE.
    A = np.array([[-0.5, 2.0, 0.0], [-2.0, -0.5, 0.0], [0.0, 0.0, -0.1]])
    y0 = np.array([1.0, 0.0, 20.0])
    for rtol in (1e-3, 1e-7):
        sol = solve_dde(lambda t, y, yd: A @ y, (0.0, 10.0), y0, 100.0, rtol=rtol, atol=1e-9)
        h0 = select_initial_step(
            lambda t, y: A @ y, 0.0, y0, 10.0, np.inf, A @ y0, 1,
            RK45.error_estimator_order, rtol, 1e-9,
        )  # fmt: skip
        assert sol.t[1] - sol.t[0] == pytest.approx(h0, rel=1e-12)


def cm(c: complex) -> np.ndarray:
    """The real 2 x 2 matrix of multiplication by c."""
    return np.array([[c.real, -c.imag], [c.imag, c.real]])


def mode_problem(lam: complex, b: complex, tau: float):
    """y' = a y + b y(t - tau) in the real form, with a chosen so that lam is a root: then
    y = exp(lam t) (history and solution alike) is exact."""
    a = lam - b * np.exp(-lam * tau)

    def exact(t):
        z = np.exp(lam * np.asarray(t, dtype=float))
        return np.array([z.real, z.imag])

    return cm(a), cm(b), exact


def test_one_hard_trace_among_trivial_ones():
    """Each trace meets the tolerance: the batch norm is the worst trace's, not the mean."""
    B = 8
    A0, A1, exact = mode_problem(-0.2 + 3j, -2 + 1j, 0.3)
    tau = np.array([0.3] + [1.0] * (B - 1))

    def fun(t, y, yd):
        out = np.zeros((B, 2))
        out[0] = A0 @ y[:2] + A1 @ yd[0]
        return out.ravel()  # the other traces stay at their constant history

    def history(t):
        h = np.ones((B, 2))
        h[0] = exact(t)
        return h.ravel()

    times = np.linspace(0.0, 10.0, 201)
    for rtol in (1e-4, 1e-6, 1e-8):
        sol = solve_dde(
            fun, (0.0, 10.0), history, tau, rtol=rtol, atol=1e-12, t_eval=times, batch=B
        )
        assert np.max(np.abs(sol.y[:2] - exact(times))) < 2.0 * rtol
        assert np.max(np.abs(sol.y[2:] - 1.0)) == 0.0


def test_error_proportional_to_rtol_with_a_delay_much_shorter_than_the_step():
    """tau = 0.01 against steps of 0.03 to 0.15: every step overlaps the delay and is iterated
    on its own continuous extension; the error stays within a small multiple of rtol."""
    A0, A1, exact = mode_problem(-0.1 + 2j, -3 + 1j, 0.01)
    times = np.linspace(0.0, 10.0, 201)
    for rtol in (1e-4, 1e-5, 1e-6, 1e-8):
        sol = solve_dde(
            lambda t, y, yd: A0 @ y + A1 @ yd,
            (0.0, 10.0),
            exact,
            0.01,
            rtol=rtol,
            atol=1e-12,
            t_eval=times,
        )
        assert sol.nfixed_point > 0 and 10.0 / sol.naccept > 2 * 0.01
        assert np.max(np.abs(sol.y - exact(times))) < 2.0 * rtol


def test_nfev_pinned_on_a_reference_problem():
    """The step count on a mode problem whose scaled error has one component of size 1 and
    three at the absolute tolerance's scale, at its exact accuracy."""
    A0, A1, exact = mode_problem(-0.2 + 3j, -2 + 1j, 0.7)
    A0, A1 = np.kron(np.eye(2), A0), np.kron(np.eye(2), A1)
    scales = np.array([1.0, 1.0, 1e-12, 1e-12])

    def history(t):
        return scales * np.tile(exact(t), 2)

    rtol = 1e-6
    sol = solve_dde(lambda t, y, yd: A0 @ y + A1 @ yd, (0.0, 10.0), history, 0.7, rtol=rtol,
                    atol=1e-12)  # fmt: skip
    assert np.max(np.abs(sol.y[:2] - exact(sol.t))) < 2 * rtol
    # Pinned at this commit (RK45): the RMS norm of the scaled error over the four components,
    # which is the max norm / sqrt(2) here; the max norm would take more steps.
    assert sol.nfev == 944
    # The same in batch mode: two traces of these four components (one delay per trace).
    B = 2
    batch = solve_dde(
        lambda t, y, yd: (y.reshape(B, 4) @ A0.T + yd @ A1.T).ravel(),
        (0.0, 10.0),
        lambda t: np.tile(history(t), B),
        np.full(B, 0.7),
        rtol=rtol,
        atol=1e-12,
        batch=B,
    )
    for b in range(B):
        assert np.max(np.abs(batch.y[4 * b : 4 * b + 2] - exact(batch.t))) < 2 * rtol
    assert batch.nfev == 950
