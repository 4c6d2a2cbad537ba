"""The realisation checker's bounds and the automatic observer decay's rule, as exact invariants.

References: delay profiles whose rate and range are known in closed form (a line of slope
tau_rate (1 +/- 2e-6), a ramp crossing 0 at a known time), and an independent CVXPY + Clarabel
model of (14) with the observer's decay LMI (:mod:`lmi14_reference`, written from the proof) for
the feasible decays, against which ``observer_decay="auto"``'s documented rule is checked: the
decay used is the loop's rate when twice the rate is feasible, and otherwise half the largest
feasible decay (to within the bisection's factor of sqrt 2).
"""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import cvxpy as cp
import numpy as np
import pytest
from lmi14_reference import lmi14_by_terms

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.realisation import RealisationChecker

# -- the realisation checker ------------------------------------------------------------------


def checked(plant, times):
    checker = RealisationChecker(plant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dc.RealisationWarning)
        checker.on_step(times[:-1], times[1:])
    return checker.violations


@pytest.mark.parametrize("tau_rate", [0.9, 0.5])
def test_rate_violations_just_above_and_below_the_bound(tau_rate):
    """The default tol is 1e-6 of max(1, tau_rate): a rate of tau_rate (1 + 2e-6) exceeds it
    for tau_rate = 0.9 (by 1.8e-6) and not for 0.5 (by 1e-6, the tolerance itself); a rate of
    tau_rate (1 - 2e-6) never does."""
    times = np.linspace(100.0, 101.0, 11)
    for factor, reported in [(1 + 2e-6, tau_rate > 0.5), (1 - 2e-6, False)]:
        rate = tau_rate * factor
        # constant on the constructor's sample [0, 20], then the line from t = 100 on
        plant = dc.UncertainDelaySystem(
            [[-1.0]], [[1.0]], tau_max=5.0, tau_rate=tau_rate,
            tau=lambda t, r=rate: 0.2 + r * max(t - 100.0, 0.0),
        )  # fmt: skip
        found = checked(plant, times)
        assert ("tau rate" in found) is reported
        if reported:
            assert found["tau rate"].t == pytest.approx(100.1)
            assert found["tau rate"].value == pytest.approx(rate, rel=1e-9)


def test_a_delay_dipping_below_zero_is_reported():
    """tau = 0.5 - 0.8 (t - 120) from t = 120 crosses 0 at 120.625 (its rate is negative)."""
    plant = dc.UncertainDelaySystem(
        [[-1.0]], [[1.0]], tau_max=1.0, tau_rate=0.5,
        tau=lambda t: 0.5 - 0.8 * max(t - 120.0, 0.0),
    )  # fmt: skip
    times = np.round(np.arange(119.0, 121.0 + 1e-9, 0.01), 10)
    try:
        found = checked(plant, times)
    except dc.RealisationError as error:
        # the stricter policy: a negative delay (an advance) is refused outright
        assert "t = 120.63 " in str(error)
    else:
        assert set(found) == {"tau range"}
        assert found["tau range"].t == pytest.approx(120.63)
        assert found["tau range"].value == pytest.approx(0.5 - 0.8 * 0.63)
    # and a delay that only touches 0 is not
    touching = dc.UncertainDelaySystem(
        [[-1.0]], [[1.0]], tau_max=1.0, tau_rate=0.5,
        tau=lambda t: max(0.5 - 0.8 * max(t - 120.0, 0.0), 0.0),
    )  # fmt: skip
    assert checked(touching, times) == {}


# -- the automatic observer decay -------------------------------------------------------------


def reference_data(plant, exo):
    n, m = plant.B.shape
    uncertain = bool(plant.Dunc.size)
    return SimpleNamespace(
        A=plant.A, Ad=plant.Ad, B=plant.B, W=exo.W, V=exo.V, Dunc=plant.Dunc, E1=plant.E1,
        E2=plant.E2, tau_rate=plant.tau_rate, has_uncertainty=uncertain,
        sizes=(n, m, exo.W.shape[0], plant.Dunc.shape[1] if uncertain else 0,
               plant.E1.shape[0] if uncertain else 0),
    )  # fmt: skip


def decay_feasible(data, alpha, beta, bound=1e4) -> bool:
    """(14) with the observer's decay LMI P2 (W + LBV) + (.)' + 2 beta P2 < 0 (in H = P2 L),
    posed as the design poses it (minimise t: both <= t I, X, P1_bar, P2 >= -t I, every
    unknown's Frobenius norm <= bound), modelled in CVXPY on :func:`lmi14_by_terms`."""
    n, m, q, _, _ = data.sizes
    u = {
        "X": cp.Variable((n, n), symmetric=True),
        "P1_bar": cp.Variable((n, n), symmetric=True),
        "P2": cp.Variable((q, q), symmetric=True),
        "H": cp.Variable((q, n)),
        "Y": cp.Variable((m, n)),
        **{f"Q{i}_bar": cp.Variable((n, n)) for i in (1, 2, 3)},
        "Q4_bar": cp.Variable((n, q)),
    }
    t = cp.Variable()
    M = lmi14_by_terms(data, alpha, u)
    observer = u["P2"] @ data.W + u["H"] @ data.B @ data.V
    observer = observer + observer.T + 2 * beta * u["P2"]
    cons = [t * np.eye(M.shape[0]) - (M + M.T) / 2 >> 0]
    cons.append(t * np.eye(q) - (observer + observer.T) / 2 >> 0)
    cons += [u[k] + t * np.eye(u[k].shape[0]) >> 0 for k in ("X", "P1_bar", "P2")]
    cons += [cp.norm(z, "fro") <= bound for z in u.values()]
    problem = cp.Problem(cp.Minimize(t), cons)
    problem.solve(solver=cp.CLARABEL)
    assert problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    return float(t.value) < 0


def loop_rate(plant, K):
    return -float(np.max(np.linalg.eigvals(plant.A + plant.Ad + plant.B @ K).real))


def quiet(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dc.SlowObserverWarning)
        return dc.dobc_design(*args, **kw)


def test_auto_observer_decay_is_the_loop_rate_when_twice_it_is_feasible():
    plant = dc.UncertainDelaySystem(
        [[-1.0, 0.3], [0.0, -1.0]], [[1.0], [0.5]], Ad=[[0.1, 0.0], [0.1, 0.2]],
        tau_max=1.0, tau_rate=0.3,
    )  # fmt: skip
    exo = dc.ExosystemDisturbance([[0.0, 1.0], [-1.0, 0.0]], [[1.0, 0.0]])
    alpha = (1.0, 1.0, 1.0, 1.0)
    plain = quiet(plant, exo, alpha=alpha, observer_decay=0.0)
    rate = loop_rate(plant, plain.K)
    assert decay_feasible(reference_data(plant, exo), alpha, 2 * rate)
    design = quiet(plant, exo, alpha=alpha)
    assert design.observer_decay == pytest.approx(rate, rel=1e-6)
    assert design.solver["auto_decay"]["chosen"] == design.observer_decay
    observer = exo.W + design.L @ plant.B @ exo.V
    assert np.max(np.linalg.eigvals(observer).real) < -design.observer_decay


def test_auto_observer_decay_backs_off_from_the_feasible_limit():
    """The fighter: twice the loop's rate is infeasible, so the decay used is half the largest
    feasible one, which the bisection finds to within a factor sqrt 2 from below."""
    plant, exo = fighter.plant(), fighter.exosystem()
    alpha = (1.0, 1.0, 1.0, 1.0)
    data = reference_data(plant, exo)
    plain = quiet(plant, exo, alpha=alpha, observer_decay=0.0)
    rate = loop_rate(plant, plain.K)
    assert not decay_feasible(data, alpha, 2 * rate)
    lo, hi = 0.0, 2 * rate  # the independent feasibility limit, to 2 %
    while hi - lo > 2e-2 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if decay_feasible(data, alpha, mid) else (lo, mid)
    design = quiet(plant, exo, alpha=alpha)
    decay = design.observer_decay
    # measured: the limit is 1.49 to 1.50 and the decay used 0.587 (without the back-off it
    # would be 1.17, above half the limit)
    assert 0.5 * lo / math.sqrt(2) * 0.98 <= decay <= 0.5 * hi * 1.02
