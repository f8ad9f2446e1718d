"""
Mode shapes and frequencies of the smart arm
============================================

Build the assumed-mode model of the paper's arm, plot its first three
free-hub vibration modes, and compare the frequencies with the hub free and
with the hub locked (see :doc:`/theory`).
"""

# %%
# The model
# ---------
# ``ArmParameters.paper()`` is Table 1 of the paper plus the documented
# choices (hub inertia, PZT permittivity, damping). Six assumed modes are
# plenty: adding more changes the first three frequencies by less than 1e-7.
import matplotlib.pyplot as plt
import numpy as np

import smartbeam

params = smartbeam.ArmParameters.paper()
arm = smartbeam.FlexibleArm(params, n_modes=6)
print(arm)

# %%
# Free-hub mode shapes
# --------------------
# ``mode_shapes`` returns the absolute transverse displacement
# :math:`x\theta + w(x)` of each mode, scaled to a unit tip displacement. With
# the hub free, the hub turns against the beam in each mode, so the root slope
# is the hub angle, not zero: clearly so for mode 1, while the higher modes
# move the hub less. The shaded band is the patch-covered root.
x = np.linspace(0.0, params.beam.length, 401)
shapes = arm.mode_shapes(x, hub="free")
freqs = arm.natural_frequencies()
fig, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
ax.axvspan(params.actuator.start, params.actuator.end, color="0.9", label="PZT patches")
for j in range(3):
    ax.plot(x, shapes[:, j], label=f"mode {j + 1}: {freqs[j]:.2f} Hz")
ax.axhline(0.0, color="k", lw=0.5)
ax.set(xlabel="x [m]", ylabel="displacement / tip displacement", title="Free-hub modes")
ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5))

# %%
# Hub free versus hub locked
# --------------------------
# Locking the hub is one constraint, so the hub-locked frequencies interlace
# with the free-hub ones (the rigid mode counting as 0 Hz): every frequency
# drops, the first one most, since its motion involves the hub most. The
# hub-locked frequencies are also the zeros of :math:`\tau \to \theta`.
clamped = arm.clamped_frequencies()
idx = np.arange(1, 4)
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for shift, values, label in [(-0.2, freqs, "hub free"), (0.2, clamped, "hub locked")]:
    bars = ax.bar(idx + shift, values[:3], width=0.4, label=label)
    ax.bar_label(bars, fmt="%.2f", fontsize="small")
ax.set(xticks=idx, xlabel="mode", ylabel="frequency [Hz]", title="Natural frequencies")
ax.legend()
plt.show()
