"""
Monte Carlo over the uncertainty set and the delay bounds
=========================================================

Theorem 1 certifies the loop for *every* F(t) with F'F <= I (4) and every delay with
0 <= tau(t) <= 1, d tau/dt <= 0.5 (2), not just for the printed F(t) and the sinusoidal tau(t).
:func:`dobc_control.monte_carlo` draws such realisations, half of them smooth random matrix
sinusoids, half "extreme" ones (matrices with all singular values 1, switched every 2 s, with a
delay sweeping [0, 1] at the largest allowed rate), and steps them together in vectorised
batches. Sixteen traces of 10 s here; a campaign of thousands can run on a process pool or a Dask
cluster through ``executor=``.
"""

import matplotlib.pyplot as plt
import numpy as np

import dobc_control as dc
from dobc_control.examples import fighter

plant, exo = fighter.plant(), fighter.exosystem()
design = dc.dobc_design(plant, exo, observer_decay=0.5)
campaign_options = dict(
    n=16, seed=1, progress=False, T=10.0, x0=fighter.X0, xi0=fighter.XI0, dhat0=fighter.D_HAT0
)
mc = dc.monte_carlo(plant, exo, design, **campaign_options)
print(mc.message)
print(mc.summary_frame().to_string(float_format=lambda v: f"{v:.3g}"))

# %%
# Every trace, each state: the spread the uncertainty and the delay leave.
outputs = np.asarray(mc.outputs)  # (signals, traces, time)
fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True, layout="constrained")
for i, (ax, label, unit) in enumerate(
    zip(axes, fighter.STATE_NAMES, fighter.STATE_UNITS, strict=True)
):
    for b, sample in enumerate(mc.samples):
        color = "C0" if sample.kind == "smooth" else "C3"
        ax.plot(mc.time, outputs[i, b], color=color, alpha=0.5, lw=1)
    ax.set_ylabel(f"{label} [{unit}]")
    ax.grid(True, alpha=0.3)
axes[0].plot([], [], color="C0", label="smooth F(t), tau(t)")
axes[0].plot([], [], color="C3", label="extreme F(t), tau(t)")
# the legend above the panels, off the traces
fig.legend(loc="outside upper center", ncols=2, fontsize="small")
axes[0].set_title(f"{len(mc.samples)} traces of the DOBC loop")
axes[-1].set_xlabel("time t [s]")

# %%
# The summary per trace: the settling time and the error ``max |x_i|`` over the last 5 s.
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
kinds = [s.kind for s in mc.samples]
colors = ["C0" if k == "smooth" else "C3" for k in kinds]
ax.scatter(mc.summary["settling_time"], mc.summary["steady_state_error"], c=colors)
ax.scatter([], [], color="C0", label="smooth")
ax.scatter([], [], color="C3", label="extreme")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
ax.set_yscale("log")
# whole decades around the data, one more on each side, so that the log axis has its ticks
errors = np.asarray(mc.summary["steady_state_error"])
low, high = np.floor(np.log10(errors.min())) - 1, np.ceil(np.log10(errors.max())) + 1
ax.set_ylim(10.0**low, 10.0**high)
ax.set_xlabel("settling time (2% of the peak) [s]")
ax.set_ylabel("max |x_i| on [5, 10] s [rad, rad/s]")
ax.grid(True, which="both", alpha=0.3)
ax.set_title("Per-trace summary")

# %%
# Campaigns beyond memory
# -----------------------
# For thousands of traces, ``keep="summaries"`` returns only the table above (the traces never
# reach this process) and ``store=`` streams each batch's traces to a Parquet store as it
# completes. The same call on the same store resumes an interrupted campaign;
# :func:`dobc_control.open_campaign` reopens the store lazily and reads only what is asked.
import tempfile
from pathlib import Path

store = Path(tempfile.mkdtemp()) / "campaign"
table = dc.monte_carlo(plant, exo, design, keep="summaries", store=store, **campaign_options)
campaign = dc.open_campaign(store)
print(campaign.complete, campaign.traces.count_rows(), "rows of", campaign.signals)
print("same summaries as in memory:", table.equals(mc.summary_frame()))
theta = campaign.read_traces([0, 1], signals=["theta"])[0]  # (traces, time)
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for b, style in ((0, "-"), (1, "--")):
    label = f"trace {b} ({mc.samples[b].kind})"
    ax.semilogy(campaign.time, np.abs(theta[b]) + 1e-16, style, label=label)
ax.set_ylim(1e-10, 1.0)
ax.set_xlabel("time t [s]")
ax.set_ylabel("|theta| [rad]")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
ax.set_title("Two traces read back from the store")
