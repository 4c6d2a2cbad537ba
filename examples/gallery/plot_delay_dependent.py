"""
Delay-dependent DOBC design for a plant whose delay matters
===========================================================

Theorem 1 is delay-independent: it certifies designs stable for every delay size. The classic
plant A = [[0, 0], [0, 1]], Ad = [[-1, -1], [0, -0.9]], B = [[0], [1]] has no such design (its
first state is unactuated and sees -x1(t - tau) - x2(t - tau)), so (14) is infeasible. The
delay-dependent condition (S11) of the theory page certifies designs for delays bounded by
``tau_max``; :func:`dobc_control.max_delay` finds the largest bound it certifies.
"""

import matplotlib.pyplot as plt
import numpy as np

import dobc_control as dc
from dobc_control.examples import bounded_delay

# tau(t) in [0, 1] with rate at most 0.2, as the certificate asks
plant = bounded_delay.plant(tau=lambda t: 0.5 + 0.5 * np.sin(0.4 * t))
exo = bounded_delay.exosystem()  # a harmonic d at 1 rad/s

try:
    dc.dobc_design(plant, exo)
except dc.InfeasibleLMIError as exc:
    print("Theorem 1:", exc)

design = dc.dobc_design(plant, exo, method="delay-dependent")
print(design)

# %%
# The certificate covers every delay with 0 <= tau(t) <= 1 and tau'(t) <= 0.2. For constant
# delays the nominal loop in (x, e) can be checked exactly by its imaginary-axis crossings:
# it is stable on all of [0, 1], and loses stability at a finite delay (as every loop of this
# plant must).
n, q = 2, 2
A_cl = np.block(
    [
        [plant.A + plant.B @ design.K, plant.B @ exo.V],
        [np.zeros((q, n)), exo.W + design.L @ plant.B @ exo.V],
    ]
)
Ad_cl = np.block([[plant.Ad, np.zeros((n, q))], [np.zeros((q, n + q))]])
print("stable constant delays in [0, 1]:", dc.stable_delay_intervals(A_cl, Ad_cl, 1.0))
print(f"delay margin of the nominal loop: {dc.delay_margin(A_cl, Ad_cl):.4g} s")

# %%
# A simulation with the time-varying delay: the state converges and the observer's estimate
# d_hat locks on to the harmonic disturbance.
resp = dc.simulate(plant, exo, design, T=40.0, x0=[1.0, -0.5], xi0=[1.0, 0.0])
fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True, layout="constrained")
axes[0].plot(resp.time, resp.outputs[0], label="x1")
axes[0].plot(resp.time, resp.outputs[1], label="x2")
axes[0].set_ylabel("state (dimensionless)")
axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
axes[1].plot(resp.time, resp.outputs[2], label="d")
axes[1].plot(resp.time, resp.outputs[3], "--", label="d_hat")
axes[1].set_ylabel("disturbance")
axes[1].set_xlabel("t [s]")
axes[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
for ax in axes:
    ax.grid(True, alpha=0.3)

# %%
# The largest tau_max the condition certifies at tau_rate = 0.2, and with a bound on the gain,
# ||K||_2 <= 2, for an actuator-friendly design. Fixing the scalars (epsilon, rho) found by the
# search at tau_max = 1 makes each bisection step a single solve (without ``scalars=`` every
# step runs the search, about twenty solves, and may certify a little more).
print(dc.max_delay(plant, exo, tau_cap=10.0, tol=0.01, scalars=design.scalars))
bounded = dc.dobc_design(plant, exo, method="delay-dependent", gain_bound=2.0)
print(dc.max_delay(plant, exo, tau_cap=10.0, tol=0.01, gain_bound=2.0, scalars=bounded.scalars))
