"""analyse_design: the nominal loop's roots and margins, against the full (x, e) system."""

import numpy as np
import pytest

import dobc_control as dc
from dobc_control.examples import fighter


@pytest.fixture(scope="module")
def case():
    plant, exo = fighter.plant(), fighter.exosystem()
    return plant, exo, dc.dobc_design(plant, exo, observer_decay=0.5)


def test_roots_are_those_of_the_block_triangular_loop(case):
    """Nominally e' = (W + LBV) e and x' = (A + BK) x + Ad x(t - tau) + BV e: the (x, e) loop's
    rightmost roots are the union of the x-part's roots and eig(W + LBV)."""
    plant, exo, design = case
    analysis = dc.analyse_design(plant, exo, design, tau=0.7, k=6)
    n, q = 3, 3
    A_full = np.block(
        [
            [plant.A + plant.B @ design.K, plant.B @ exo.V],
            [np.zeros((q, n)), exo.W + design.L @ plant.B @ exo.V],
        ]
    )
    Ad_full = np.block([[plant.Ad, np.zeros((n, q))], [np.zeros((q, n + q))]])
    full = dc.rightmost_roots(A_full, Ad_full, 0.7, k=9)
    union = np.concatenate([analysis.rightmost_roots, analysis.observer_eigenvalues])
    for root in full:
        assert np.min(np.abs(union - root)) < 1e-7 * max(1.0, abs(root))
    assert analysis.spectral_abscissa == pytest.approx(analysis.rightmost_roots.real.max())


def test_delay_independent_certificate_means_no_finite_delay_margin(case):
    plant, exo, design = case
    analysis = dc.analyse_design(plant, exo, design, robustness=True)
    assert analysis.delay_margin == np.inf
    assert analysis.stable_delay_intervals == [(0.0, plant.tau_max)]
    assert analysis.spectral_abscissa < 0
    # Feasible at the plant's own data, so the margins of (14) reach past scale 1 and rate 0.5.
    assert analysis.uncertainty_margin.value >= 1.0
    assert analysis.delay_rate_margin.value >= plant.tau_rate
    text = str(analysis)
    assert "delay margin: inf" in text and "margin of (14)" in text


def test_printed_gains_and_bad_input(case):
    plant, exo, _ = case
    printed = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    analysis = dc.analyse_design(plant, exo, printed)
    np.testing.assert_allclose(
        np.sort_complex(analysis.observer_eigenvalues),
        np.sort_complex(np.linalg.eigvals(exo.W + fighter.L_PRINTED @ plant.B @ exo.V)),
    )
    with pytest.raises(ValueError, match="robustness=True needs a Theorem 1 design"):
        dc.analyse_design(plant, exo, printed, robustness=True)
    with pytest.raises(ValueError, match="design must be a ControllerObserver"):
        dc.analyse_design(plant, exo, fighter.K_PRINTED)


def test_robustness_of_a_plant_without_uncertainty():
    """No uncertainty structure: no uncertainty margin, but the delay-rate margin, which the
    certificate's own rate (the plant's tau_rate) lies within."""
    plant = fighter.plant()
    nominal = dc.UncertainDelaySystem(
        plant.A, plant.B, Ad=plant.Ad, tau=plant.tau, tau_max=plant.tau_max, tau_rate=plant.tau_rate
    )
    exo = fighter.exosystem()
    design = dc.dobc_design(nominal, exo, observer_decay=0.0)
    analysis = dc.analyse_design(nominal, exo, design, robustness=True)
    assert analysis.uncertainty_margin is None
    assert analysis.delay_rate_margin.value >= plant.tau_rate
    assert "margin of (14)" in str(analysis)
