"""
The paper's example: Figures 1-3 from a certified design
========================================================

Section 5 of the paper: the longitudinal dynamics of a fighter at H = 2800 ft, V = 0.5 M, with a
time-varying delay, norm-bounded uncertainty and a harmonic disturbance of 1.5 rad/s on both
inputs. We solve LMI (14) at alpha = (1, 1, 1, 1), with ``observer_decay=0.5`` so that the
observer is fast (Theorem 1 alone leaves its speed free), check the answer with numpy, and draw
the paper's Figures 1-3 from the simulation with tau(t) = 0.5 + 0.5 sin t and the printed F(t).
"""

import numpy as np

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.plotting import plot_disturbance_estimate, plot_states

plant, exo = fighter.plant(), fighter.exosystem()
design = dc.dobc_design(plant, exo, alpha=fighter.ALPHA, observer_decay=0.5)
print(design)

# %%
# The design is certified: the numpy check of (14), block by block.
print(design.report)

# %%
# Simulate 20 s from the paper's initial values and draw Figure 1 (the states).
resp = dc.simulate(plant, exo, design, 20.0, x0=fighter.X0, xi0=fighter.XI0, dhat0=fighter.D_HAT0)
fig_states = plot_states(resp, units=fighter.STATE_UNITS)

# %%
# Figure 2: the first disturbance channel and its estimate. The disturbance is an input
# perturbation, added to the control surface deflections, so its unit is rad.
fig_d1 = plot_disturbance_estimate(resp, 0, unit="rad")

# %%
# Figure 3: the second channel (each figure in a cell of its own, drawn at full width).
fig_d2 = plot_disturbance_estimate(resp, 1, unit="rad")

# %%
# The paper's printed gains give a stable loop too, although their certificate violates (14)
# (see the findings page): the largest state after 15 s, for both designs.
printed = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
resp_printed = dc.simulate(
    plant, exo, printed, 20.0, x0=fighter.X0, xi0=fighter.XI0, dhat0=fighter.D_HAT0
)
late = resp.time >= 15.0
for name, r in (("certified design", resp), ("printed gains", resp_printed)):
    x = np.asarray(r.outputs)[: plant.nstates]
    print(f"{name:17s} max |x_i| on [15, 20] s:", np.abs(x[:, late]).max(axis=1))
