"""The paper's example (section 5): longitudinal dynamics of a fighter at H = 2800 ft, V = 0.5 M.

Importable by tests, notebooks, the docs and the command line, so that every one of them uses the
same numbers. The matrices A, Ad, B are used exactly as printed.

Two facts checked against the printed numbers shape this module:

* The printed E1 is 2 x 3 while E2 is 3 x 3, and both share one 3 x 3 F(t) in (3); that is
  inconsistent. :data:`E1` here is the faithful repair that keeps every printed number: a zero third
  row, so that D F E1 equals using the first two columns of the printed F. The printed matrix is
  kept as :data:`E1_PRINTED`, which :class:`~dobc_control.UncertainDelaySystem` refuses.
* The printed solution of (14) (:data:`PRINTED_CERTIFICATE`) does not satisfy (14): its observer
  block Lambda22 has largest eigenvalue +4.489. Its gains :data:`K_PRINTED`, :data:`L_PRINTED`
  still give a stable closed loop in simulation.
"""

from __future__ import annotations

import numpy as np

from ..profiles import DiagonalSinusoidUncertainty, SinusoidalDelay
from ..systems import ExosystemDisturbance, UncertainDelaySystem

__all__ = [
    "ALPHA",
    "D_HAT0",
    "E1_PRINTED",
    "K_PRINTED",
    "L_PRINTED",
    "PRINTED_CERTIFICATE",
    "TAU_MAX",
    "TAU_RATE",
    "X0",
    "XI0",
    "XI_HAT0",
    "F_paper",
    "exosystem",
    "plant",
    "tau_paper",
]

A = np.array([[1.0, 0.0, 0.0], [1.0, -0.87, 43.2], [0.0, 0.99, -1.34]])
AD = np.array([[0.8, 0.0, 0.0], [0.0, -0.87, 0.0], [0.0, 0.99, -1.0]])
B = np.array([[1.0, 0.0], [-17.25, -1.58], [-0.17, -0.25]])
DUNC = np.eye(3)
E1_PRINTED = np.array([[0.2, 0.0, 0.0], [0.0, 0.2, 0.0]])
E1 = np.vstack([E1_PRINTED, np.zeros((1, 3))])
E2 = 0.3 * np.eye(3)
TAU_MAX = 1.0
TAU_RATE = 0.5
W = np.array([[0.0, 1.5, 0.0], [-1.5, 0.0, 0.0], [0.0, 0.0, -1.5]])
V = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
ALPHA = (1.0, 1.0, 1.0, 1.0)

STATE_NAMES = ["theta", "theta_dot", "alpha_aoa"]
STATE_UNITS = ["rad", "rad/s", "rad"]
INPUT_NAMES = ["delta_z1", "delta_z2"]

#: Initial values of section 5: x0, d0 = V xi0 = [-0.12, -0.13], dhat0 = [-0.1, -0.1].
X0 = np.array([0.1, -0.1, 0.0])
D0 = np.array([-0.12, -0.13])
D_HAT0 = np.array([-0.1, -0.1])
XI0 = np.linalg.pinv(V) @ D0
XI_HAT0 = np.linalg.pinv(V) @ D_HAT0

#: The gains printed in section 5.
K_PRINTED = np.array([[-5.8547, -5.5824, 0.2322], [49.7211, 69.8247, 14.9872]])
L_PRINTED = np.array(
    [[-0.0484, 0.1289, 0.0014], [0.1239, -0.0153, -0.0006], [0.0001, -0.0013, 0.0003]]
)

#: The solution of (14) printed in section 5 (it violates (14); see the module docstring).
PRINTED_CERTIFICATE = {
    "X": np.array([[0.9948, 0.0053, -0.8577], [0.0053, 1.4813, 0.2789], [-0.8577, 0.2789, 3.1306]]),
    "P1_bar": np.array(
        [[4.5197, -0.2276, 0.9174], [-0.2276, 8.3131, 0.1340], [0.9174, 0.1340, 8.5229]]
    ),
    "P2": np.array([[5.1318, 1.5042, 0.0211], [1.5042, 5.7386, 0.0549], [0.0211, 0.0549, 2.5446]]),
    "H": np.array(
        [[-0.0621, 0.6382, 0.0061], [0.6382, 0.1058, -0.0014], [0.0061, -0.0014, 0.0006]]
    ),
    "Y": np.array([[-6.0529, -8.2356, 4.1912], [36.9789, 107.8751, 23.7502]]),
    "Q1_bar": np.array(
        [[-0.0236, 0.0841, -0.6509], [0.0841, -2.1655, -0.2406], [-0.6509, -0.2406, -1.0964]]
    ),
    "Q2_bar": np.array(
        [[-0.3248, 0.0271, 0.2028], [0.0271, -0.4675, -0.0972], [0.2028, -0.0972, -1.3232]]
    ),
    "Q3_bar": np.array(
        [[-1.3548, 0.0276, -0.1409], [0.0276, -1.3193, -0.0166], [-0.1409, -0.0166, -1.2556]]
    ),
    "Q4_bar": np.array(
        [[0.1916, -1.1576, -0.1207], [-1.1576, -0.2321, -0.0523], [-0.1207, -0.0523, -0.0028]]
    ),
}


#: tau(t) = 0.5 + 0.5 sin t: it meets (2) with tau_M = 1, tau_D = 0.5 exactly. The paper does not
#: say which tau(t) it simulates; this one uses the bounds to the full.
tau_paper = SinusoidalDelay(mean=0.5, amplitude=0.5, omega=1.0)
#: F(t) = diag(sin t / 2, cos t / 2, sin t / 2), as printed in section 5.
F_paper = DiagonalSinusoidUncertainty(
    amplitudes=(0.5, 0.5, 0.5), omegas=(1.0, 1.0, 1.0), phases=(0.0, np.pi / 2, 0.0)
)


def plant(**kwargs) -> UncertainDelaySystem:
    """The fighter plant of section 5 with tau(t) = 0.5 + 0.5 sin t and the printed F(t).

    Keyword arguments override the defaults (for example ``tau=0.7`` or ``F=None``).
    """
    options = dict(
        Ad=AD,
        Dunc=DUNC,
        E1=E1,
        E2=E2,
        tau_max=TAU_MAX,
        tau_rate=TAU_RATE,
        tau=tau_paper,
        F=F_paper,
        name="fighter",
        states=STATE_NAMES,
        inputs=INPUT_NAMES,
    )
    options.update(kwargs)
    return UncertainDelaySystem(A, B, **options)


def exosystem(**kwargs) -> ExosystemDisturbance:
    """The exosystem of section 5: a harmonic of 1.5 rad/s on both inputs, plus a decaying mode."""
    kwargs.setdefault("name", "harmonic_1p5")
    return ExosystemDisturbance(W, V, **kwargs)
