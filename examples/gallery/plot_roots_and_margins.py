"""
Characteristic roots and delay margins
======================================

Theorem 1's condition is delay-independent: a design certified by (14) keeps the nominal loop
x' = (A + BK) x + Ad x(t - tau) stable for every constant delay, so its delay margin must be
infinite. :func:`dobc_control.analyse_design` checks exactly that, beside the rightmost roots and
the observer's spectrum. A system with a finite delay margin shows what the tools report
otherwise.
"""

import matplotlib.pyplot as plt
import numpy as np

import dobc_control as dc
from dobc_control.examples import fighter

plant, exo = fighter.plant(), fighter.exosystem()
design = dc.dobc_design(plant, exo, observer_decay=0.5)
analysis = dc.analyse_design(plant, exo, design)
print(analysis)

# %%
# Rightmost roots of the open loop (A, Ad) and of the closed loop (A + BK, Ad) at tau = 1. The
# open loop has two real unstable roots; the feedback moves every root left of -1.9.
open_roots = dc.rightmost_roots(plant.A, plant.Ad, 1.0, k=8)
closed_roots = dc.rightmost_roots(plant.A + plant.B @ design.K, plant.Ad, 1.0, k=8)
fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
ax.plot(open_roots.real, open_roots.imag, "x", ms=8, label="open loop (A, Ad)")
ax.plot(closed_roots.real, closed_roots.imag, "o", mfc="none", ms=8, label="DOBC loop (A + BK, Ad)")
eig_obs = analysis.observer_eigenvalues
ax.plot(eig_obs.real, eig_obs.imag, "s", mfc="none", ms=8, label="observer eig(W + LBV)")
ax.axvline(0, color="k", lw=0.8)
ax.set_xlabel("Re s [1/s]")
ax.set_ylabel("Im s [rad/s]")
ax.set_title("Rightmost characteristic roots at tau = 1 s")
ax.grid(True, alpha=0.3)
ax.legend(fontsize="small")

# %%
# Delay margins of the fighter's nominal loops: the certified design, the paper's printed gain
# and the H-infinity baseline. All three are infinite here.
hinf = dc.robust_state_feedback(plant, gamma=1.0)
for name, K in (("DOBC", design.K), ("printed K", fighter.K_PRINTED), ("H-inf", hinf.K)):
    A_cl = plant.A + plant.B @ K
    print(
        f"{name:10s} delay margin {dc.delay_margin(A_cl, plant.Ad):g}, spectral abscissa at "
        f"tau = 1: {dc.spectral_abscissa(A_cl, plant.Ad, 1.0):+.4f}"
    )

# %%
# A system with a finite margin: x' = A x + Ad x(t - tau) with A = diag(-2, -0.9) and
# Ad = [[-1, 0], [-1, -1]] loses stability at tau = 6.1726 (a root pair crosses the imaginary
# axis at omega = sqrt(0.19)). Its spectral abscissa against the constant delay:
A = np.array([[-2.0, 0.0], [0.0, -0.9]])
Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
margin = dc.delay_margin(A, Ad)
intervals = dc.stable_delay_intervals(A, Ad, 10.0)
print(f"delay margin {margin:.6f}; stable constant delays in [0, 10]: {intervals}")
taus = np.linspace(0.0, 10.0, 81)
abscissa = [dc.spectral_abscissa(A, Ad, tau) for tau in taus]
# From tau = 4 s the abscissa is within a few hundredths of zero: the lower panel zooms in on
# the crossing.
zoom = np.linspace(4.0, 9.0, 41)
zoomed = [dc.spectral_abscissa(A, Ad, tau) for tau in zoom]
fig, (ax, ax_zoom) = plt.subplots(2, 1, figsize=(7, 5.5), layout="constrained")
for axis, x, y in ((ax, taus, abscissa), (ax_zoom, zoom, zoomed)):
    axis.plot(x, y, label="spectral abscissa")
    axis.axhline(0, color="k", lw=0.8)
    axis.axvline(margin, color="C3", ls="--", label=f"delay margin {margin:.4f} s")
    axis.set_ylabel("max Re s [1/s]")
    axis.grid(True, alpha=0.3)
ax_zoom.plot([margin], [0.0], "o", color="C3")
ax_zoom.axvspan(margin, zoom[-1], color="C3", alpha=0.08, label="unstable")
ax.set_title("Spectral abscissa against the constant delay")
ax_zoom.set_title("Zoom on tau in [4, 9] s: the crossing")
ax_zoom.set_xlabel("constant delay tau [s]")
ax.legend(loc="center right")
ax_zoom.legend(loc="lower right")

# %%
# How far (14) itself reaches at alpha = (1, 1, 1, 1): the largest scale of the uncertainty
# (E1, E2 -> s E1, s E2) and the largest delay-rate bound tau_D at which it stays feasible.
print(dc.uncertainty_margin(plant, exo))
print(dc.delay_rate_margin(plant, exo))
