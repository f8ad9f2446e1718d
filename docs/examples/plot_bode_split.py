"""
Full model versus slow and fast subsystems (Bode)
=================================================

The two-time-scale split (:ref:`theory-split`) replaces the arm by a rigid
slow subsystem driven by the hub torque and a fast flexible subsystem driven
by the PZT actuator. The Bode plots below show where each approximation holds,
and the separation report says whether the split is good enough for a slow
loop of a given bandwidth.
"""

# %%
# Split the arm
# -------------
# Three assumed modes, as in the paper's design model. The perturbation
# parameter is :math:`\varepsilon = 1/\omega_{c,1}`, the inverse of the first
# hub-locked circular frequency.
import math

import smartbeam
from smartbeam.model.plotting import plot_bode

arm = smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), n_modes=3)
model = smartbeam.split(arm)
print(model)

# %%
# Is the split valid for a 1 Hz slow loop?
# ----------------------------------------
# The report compares the slow bandwidth with the slowest fast frequency and
# the composite (slow + fast) responses with the full model, in time (the
# paper's quintic maneuver and a torque step) and over the slow band.
bandwidth = 2 * math.pi * 1.0  # 1 Hz, in rad/s
print(model.separation_report(bandwidth))

# %%
# Hub torque to hub angle
# -----------------------
# Below the first resonance the full model follows the rigid body
# :math:`1/(M_{\theta\theta} s^2)`. The channel is collocated: every resonance
# (free hub, dotted) is preceded by an anti-resonance at a hub-locked
# frequency (dashed). The vertical line is the slow bandwidth.
# smartbeam's plot functions return the figure (here a python-control
# ``ControlPlot``) without showing it; in a script, save it with
# ``cplt.figure.savefig("bode.png")``.
cplt_theta = plot_bode(model, "tau->theta", bandwidth=bandwidth)

# %%
# Hub torque to tip deflection
# ----------------------------
# The slow model of the tip is the quasi-steady deflection
# :math:`w_s(L) = \varphi(L)^T K_{qq}^{-1} z_s` (a constant gain), exact at low
# frequency. The channel is not collocated (non-minimum phase): its phase
# keeps falling past each resonance.
cplt_tip = plot_bode(model, "tau->tip", bandwidth=bandwidth)

# %%
# Actuator to sensor
# ------------------
# The PZT channel sees only the flexible modes; the fast subsystem reproduces
# it almost exactly, since for the linear arm the fast model is exact in the
# flexible coordinates (the hub is eliminated, not neglected). Poles and zeros
# interlace: the patches are collocated.
cplt_pzt = plot_bode(model, "v_pa->v_ps")
