"""decay_rate and gain_bound of Theorem 1 (S12), (S13), against independent references.

References: the characteristic roots of the nominal loop in (x, e) at constant delays (a decay
rate beta forces every root left of -beta), ||K||_2 recomputed from K, the feasibility limits of
the gain bound measured with an independent model (kappa = 30 feasible, 20 not, at alpha = 1),
and the plain (14) matrix when beta = 0.
"""

from __future__ import annotations

import numpy as np
import pytest

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.lmi.core.data import Theorem1Data
from dobc_control.lmi.core.solve import solve_problem
from dobc_control.lmi.theorem1.check import check_certificate, lmi14_matrix
from dobc_control.lmi.theorem1.model import build_theorem1_problem

ALPHA = (1.0, 1.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def data():
    return Theorem1Data.from_models(fighter.plant(), fighter.exosystem())


def solve_theorem1(data, **options):
    model = build_theorem1_problem(data, ALPHA, **options)
    assert solve_problem(model.problem)["ok"]
    return float(model.level.value), check_certificate(data, ALPHA, model.certificate(), **options)


def nominal_loop(plant, exo, K, L):
    """(x, e) of (16), (10) without uncertainty: z' = A_cl z + Ad_cl z(t - tau)."""
    n, q = plant.nstates, exo.nstates
    A_cl = np.block(
        [[plant.A + plant.B @ K, plant.B @ exo.V], [np.zeros((q, n)), exo.W + L @ plant.B @ exo.V]]
    )
    Ad_cl = np.block([[plant.Ad, np.zeros((n, q))], [np.zeros((q, n + q))]])
    return A_cl, Ad_cl


@pytest.mark.parametrize("beta", [0.1, 0.3])
def test_decay_rate_puts_every_root_left_of_minus_beta(data, beta):
    level, report = solve_theorem1(data, decay_rate=beta)
    assert level < 0 and report.feasible
    A_cl, Ad_cl = nominal_loop(fighter.plant(), fighter.exosystem(), report.K, report.L)
    for tau in np.linspace(0, fighter.TAU_MAX, 5):
        assert dc.spectral_abscissa(A_cl, Ad_cl, tau) < -beta


def test_decay_rate_zero_is_lmi14_and_larger_beta_only_tightens(data):
    cert = decayed_certificate(data, 0.2)
    plain, _ = lmi14_matrix(data, ALPHA, cert)
    zero, _ = lmi14_matrix(data, ALPHA, cert, decay_rate=0.0)
    np.testing.assert_array_equal(plain, zero)
    decayed, _ = lmi14_matrix(data, ALPHA, cert, decay_rate=0.2)
    # (S12) minus (14) is 2 beta X, 2 beta P2 and (1 - tau_D)(1 - g) P1_bar on the diagonal: PSD.
    assert np.linalg.eigvalsh(decayed - plain)[0] > -1e-9
    assert check_certificate(data, ALPHA, cert).feasible  # a certificate of (S12) is one of (14)


def decayed_certificate(data, beta):
    model = build_theorem1_problem(data, ALPHA, decay_rate=beta)
    solve_problem(model.problem)
    return model.certificate()


def test_gain_bound_limits_match_the_independent_model(data):
    level, report = solve_theorem1(data, gain_bound=30.0)
    assert level < 0 and report.feasible
    assert report.gain_norm == pytest.approx(np.linalg.norm(report.K, 2)) and report.gain_norm <= 30
    level, report = solve_theorem1(data, gain_bound=20.0)
    assert level >= 0 and not report.feasible


def test_gain_bound_check_recomputes_the_norm(data):
    _, report = solve_theorem1(data)
    # the unbounded feasibility optimum has a large gain, far above the bound checked below
    assert report.gain_norm > 100
    model = build_theorem1_problem(data, ALPHA)
    solve_problem(model.problem)
    refused = check_certificate(data, ALPHA, model.certificate(), gain_bound=30.0)
    assert not refused.feasible
    assert any("gain_bound" in v for v in refused.violated_blocks)
