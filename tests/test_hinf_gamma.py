"""Certified gammas are monotone (issue 18, trial item 1).

A certificate of (H7) or (H9) at gamma_star proves every gamma > gamma_star: the bordered matrix
only grows more negative with gamma, and the numpy check (H8) recomputes gamma_star from the
certificate. The references are that invariant and the numpy check; no earlier output of the
package enters.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import dobc_control as dc
from dobc_control.exceptions import InfeasibleLMIError


def tank():
    """The tank plant of the trial: gamma=None certified 21.86, gamma=43.7 was refused."""
    A = [[0, 0, 0], [0, -0.4, 0.4], [0, 0, -1]]
    Ad = [[0, 0.25, 0], [0, 0, 0], [0, 0, 0]]
    plant = dc.UncertainDelaySystem(
        A,
        [[0], [0], [1]],
        Ad=Ad,
        Dunc=[[1], [0], [0]],
        E1=[[0.01, 0, 0]],
        E2=[[0, 0.025, 0]],
        tau_max=4,
        tau_rate=0.05,
    )
    kw = {
        "method": "delay-dependent",
        "performance": dc.HinfPerformance(Bw=[[1], [0], [0]], Cz=[[1, 0, 0]]),
        "observer_decay": 0.05,
    }
    return plant, dc.ExosystemDisturbance.constant(1), kw


def motor():
    """A DC-motor position loop without uncertainty (an integrating plant)."""
    plant = dc.UncertainDelaySystem(
        [[0.0, 1.0], [0.0, -2.0]],
        [[0.0], [1.0]],
        Ad=[[0.0, 0.0], [0.0, -0.1]],
        tau_max=0.2,
        tau_rate=0.1,
    )
    kw = {"performance": dc.HinfPerformance(Bw=[[0.0], [1.0]], Cz=[[1.0, 0.0]])}
    return plant, dc.ExosystemDisturbance.constant(1), {**kw, "observer_decay": 0.0}


def _smallest_in(message: str) -> float:
    return float(re.search(r"smallest certified gamma is ([0-9.e+-]+)", message).group(1))


@pytest.mark.filterwarnings("ignore::dobc_control.SlowObserverWarning")
def test_twice_the_minimised_gamma_is_certified_on_the_tank():
    plant, exo, kw = tank()
    best = dc.dobc_design(plant, exo, **kw)
    given = dc.dobc_design(plant, exo, gamma=2 * best.gamma, **kw)
    # Certified, and at most the gamma asked for, by the numpy check of (H9) at that gamma.
    assert given.hinf_report.feasible and given.hinf_report.gamma == pytest.approx(2 * best.gamma)
    assert given.gamma <= 2 * best.gamma
    assert np.max(np.linalg.eigvalsh(given.hinf_report.matrix)) < 0


def test_the_smallest_certified_gamma_of_a_message_is_certifiable_on_the_motor():
    plant, exo, kw = motor()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dc.SlowObserverWarning)
        minimised = dc.dobc_design(plant, exo, **kw)
        with pytest.raises(InfeasibleLMIError, match="smallest certified gamma") as info:
            dc.dobc_design(plant, exo, gamma=1e-6, **kw)
        named = _smallest_in(str(info.value))
        # The message names the smallest gamma the solves certified: no more than the minimised
        # one, and certifiable itself (every gamma above a certified one is).
        assert named <= minimised.gamma * (1 + 1e-6)
        again = dc.dobc_design(plant, exo, gamma=named * (1 + 1e-5), **kw)
    assert again.hinf_report.feasible and again.gamma <= named * (1 + 1e-5)
