"""
Truncation correction of the collocated PZT pair
================================================

The PZT actuator is a moment couple at the patch edges and the sensor reads
the slope change over the patch, so every assumed mode, however high, couples
to both: a model that keeps 3 modes misses a fifth of the static
actuator-to-sensor gain and puts the collocated zeros 6 % and 15 % too high.
``FlexibleArm(params, n, correction="static")`` (the default) adds the static
response of the modes left out as a feedthrough ``D``
(see :ref:`theory-truncation`). Here we compare plain truncation, the
corrected model and the converged (40-mode) model.
"""

# %%
# Three models of the same arm
# ----------------------------
# ``correction="none"`` is plain modal truncation; the default adds
# ``arm.D_residual``; the 40-mode corrected model serves as the converged
# reference (it agrees with an independent finite-element model to better than
# 1e-5 in this band).
import matplotlib.pyplot as plt
import numpy as np

from smartbeam import ArmParameters, FlexibleArm
from smartbeam.model import truncation_report, undamped_zeros

params = ArmParameters.paper()
plain = FlexibleArm(params, 3, correction="none")
corrected = FlexibleArm(params, 3)  # correction="static"
inband = FlexibleArm(params, 3, correction="inband")
reference = FlexibleArm(params, 40)
print("feedthrough v_pa -> v_ps [V/V]:", f"{corrected.feedthrough('v_ps', 'v_pa'):.5f}")
exact = corrected.static_gains("exact")[1, 1]
for name, arm in (("plain", plain), ("static", corrected), ("inband", inband)):
    dc = arm.static_gains("truncated")[1, 1] + arm.feedthrough("v_ps", "v_pa")
    print(f"{name:>7s}: DC gain v_pa -> v_ps {dc:.5f} V/V ({dc / exact - 1:+.2%} vs exact)")

# %%
# Frequency response of v_pa -> v_ps
# -----------------------------------
# Plain truncation is low everywhere below the third mode and its anti-
# resonances (the zeros) sit too high. The corrected curve lies on the
# converged one up to the second mode; the difference that remains grows
# towards the third mode: it is the dynamic part of the left-out modes, which
# no constant removes. The in-band constant of Moheimani shares the error over
# the band: better near the third mode, worse at DC.
f = np.geomspace(0.3, 80.0, 3000)
omega = 2 * np.pi * f


def response(arm):
    sys = arm.linear_system()
    g = sys.frequency_response(omega).complex
    return g[sys.output_labels.index("v_ps"), sys.input_labels.index("v_pa")]


g_ref = response(reference)
floor = np.maximum(np.abs(g_ref), abs(exact))  # relative, but not below the static gain
fig, (ax_m, ax_e) = plt.subplots(2, 1, figsize=(7.5, 6.4), sharex=True, layout="constrained")
ax_m.loglog(f, np.abs(g_ref), "k", lw=2.2, label="converged (40 modes)")
for name, arm, style in (("plain truncation, 3 modes", plain, "C3--"),
                         ("static correction, 3 modes", corrected, "C0-"),
                         ("in-band correction, 3 modes", inband, "C2:")):
    g = response(arm)
    ax_m.loglog(f, np.abs(g), style, lw=1.4, label=name)
    ax_e.semilogy(f, np.abs(g - g_ref) / floor, style, lw=1.2, label=name)
for z in undamped_zeros(reference)[:2]:
    ax_m.axvline(z, color="0.6", lw=0.8, ls=":")
ax_m.set(ylabel="|v_ps / v_pa|", title="Collocated PZT pair: actuator voltage to sensor voltage")
ax_m.legend(fontsize=8)
ax_e.axhline(2e-3, color="0.4", lw=0.8, ls="--")
ax_e.set(xlabel="frequency [Hz]", ylabel="error relative to max(|G|, static gain)",
         ylim=(1e-5, 1.0))
ax_e.grid(True, which="both", alpha=0.3)
plt.show()

# %%
# The collocated zeros against the number of modes
# ------------------------------------------------
# The zeros of v_pa -> v_ps are the frequencies at which the sensor sees
# nothing; the fast loop and its observer live next to them. Plain truncation
# converges like 1/n (still +0.9 % with 20 modes); with the static correction
# the first two zeros are within 0.2 % from 3 modes on.
sizes = np.arange(2, 21)
z_ref = undamped_zeros(reference)[:2]
errors = {"plain": [], "static": []}
for n in sizes:
    arm = FlexibleArm(params, int(n))
    errors["plain"].append(undamped_zeros(arm, feedthrough=False)[:2] / z_ref - 1)
    errors["static"].append(undamped_zeros(arm)[:2] / z_ref - 1)
fig, ax = plt.subplots(figsize=(7.5, 3.6), layout="constrained")
for k in range(2):
    ax.semilogy(sizes, np.abs([e[k] for e in errors["plain"]]), "C3o--", ms=3,
                alpha=1 - 0.4 * k, label=f"zero {k + 1}, plain truncation")
    ax.semilogy(sizes, np.abs([e[k] for e in errors["static"]]), "C0o-", ms=3,
                alpha=1 - 0.4 * k, label=f"zero {k + 1}, static correction")
ax.axhline(5e-3, color="0.4", lw=0.8, ls="--")
ax.set(xlabel="number of assumed modes", ylabel="|relative error| of the zero",
       title="Collocated v_pa -> v_ps zeros against the 40-mode model")
ax.legend(fontsize=8, ncol=2)
ax.grid(True, which="both", alpha=0.3)
plt.show()

# %%
# The truncation report
# ---------------------
# ``arm.truncation_report()`` collects these numbers for one mode count: the
# DC-gain error per channel, the zeros, and how many modes an accuracy needs.
print(truncation_report(corrected, reference_modes=20))
