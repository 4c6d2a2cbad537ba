"""
DOBC against two baselines under the harmonic disturbance
=========================================================

The paper claims zero steady-state error. We measure it against two baselines that have no
disturbance model:

* **u = K x**: the same gain K, without the compensation u_c = -d_hat (13);
* **robust H-infinity state feedback** (:func:`dobc_control.robust_state_feedback`, gamma = 1): a
  delay-independent bounded-real LMI, the counterpart of (14) without observer.

To compare with the exact steady state of :func:`dobc_control.harmonic_steady_state`, the plant
here is the nominal one (F = 0) with the constant delay tau = 1; the harmonic of 1.5 rad/s comes
from the paper's exosystem and initial value.
"""

import matplotlib.pyplot as plt
import numpy as np

import dobc_control as dc
from dobc_control.examples import fighter

plant_design, exo = fighter.plant(), fighter.exosystem()
plant = fighter.plant(tau=1.0, F=None)  # nominal, constant delay
omega, tau, T = 1.5, 1.0, 30.0

dobc = dc.dobc_design(plant_design, exo, observer_decay=0.5)
hinf = dc.robust_state_feedback(plant_design, gamma=1.0)
designs = {
    "DOBC u = Kx - d_hat": dobc,
    "u = Kx (no compensation)": dobc.without_compensation(),
    "H-inf u = K_inf x": hinf.as_design(plant, exo),
}

# %%
# The disturbance as a phasor: d(t) = Re(d_hat exp(j omega t)), from the exosystem's initial
# state (its third, decaying mode is not seen through V).
d_hat = exo.harmonic_phasor(fighter.XI0, omega)
t_check = np.linspace(0, 5, 6)
assert np.allclose(
    exo.disturbance(t_check, fighter.XI0), np.real(np.outer(d_hat, np.exp(1j * omega * t_check)))
)
print("disturbance phasor d_hat =", np.round(d_hat, 4), " amplitude", np.round(abs(d_hat), 4))

# %%
# Simulate the three loops for 30 s and compare the amplitude of the last period with the
# harmonic steady state.
responses = {}
rows = []
for name, design in designs.items():
    resp = dc.simulate(plant, exo, design, T, x0=fighter.X0, xi0=fighter.XI0, dhat0=fighter.D_HAT0)
    responses[name] = resp
    x = np.asarray(resp.outputs)[: plant.nstates]
    last_period = resp.time >= T - 2 * np.pi / omega
    simulated = np.abs(x[:, last_period]).max(axis=1)
    steady = dc.harmonic_steady_state(
        plant, design.K, omega, d_hat, tau=tau, exo=exo, L=design.L if design.compensate else None
    )
    rows.append((name, simulated, steady.amplitude))

print(f"{'loop':26s} {'state':10s} {'simulated':>11s} {'steady state':>13s}")
for name, simulated, predicted in rows:
    for label, s, p in zip(fighter.STATE_NAMES, simulated, predicted, strict=True):
        print(f"{name:26s} {label:10s} {s:11.3e} {p:13.3e}")

# %%
# The DOBC state settles to zero; both baselines keep a persistent oscillation of the size the
# frequency response predicts.
fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True, layout="constrained")
for name, resp in responses.items():
    x = np.asarray(resp.outputs)[: plant.nstates]
    for ax, xi in zip(axes, x, strict=True):
        ax.plot(resp.time, xi, label=name)
for ax, label, unit in zip(axes, fighter.STATE_NAMES, fighter.STATE_UNITS, strict=True):
    ax.set_ylabel(f"{label} [{unit}]")
    ax.grid(True, alpha=0.3)
axes[0].set_title("Harmonic disturbance 1.5 rad/s, tau = 1 s, F = 0")
axes[0].legend(fontsize="small")
axes[-1].set_xlabel("time t [s]")

# %%
# The same on a logarithmic scale: the size of the state, ``max_i |x_i(t)|``.
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for name, resp in responses.items():
    x = np.asarray(resp.outputs)[: plant.nstates]
    ax.semilogy(resp.time, np.abs(x).max(axis=0), label=name)
ax.set_xlabel("time t [s]")
ax.set_ylabel("max_i |x_i(t)| [rad, rad/s]")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize="small")
