"""
LMI pole regions of the fast PZT loop
=====================================

:func:`smartbeam.design.design_fast_feedback` finds the PZT state feedback
:math:`v_{pa} = -K x_f` whose closed-loop poles lie in a region (minimum decay
rate, minimum damping ratio, maximum natural frequency) with
:math:`|v_{pa}| \\le 200` V guaranteed for the states a maneuver creates (see
:ref:`theory-lmi`). Change one requirement at a time and watch the poles move.
"""

# %%
# Three specifications
# --------------------
# :class:`~smartbeam.design.FastFeedbackProblem` builds the LMIs once and
# re-solves them for new values. ``achieved`` holds the values checked with numpy.
import matplotlib.pyplot as plt
import numpy as np

import smartbeam
from smartbeam.design import FastFeedbackProblem

model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), n_modes=3))
problem = FastFeedbackProblem(model)
specs = {
    "decay 1/s, damping 0.02": dict(decay_rate=1.0, min_damping=0.02),
    "decay 4/s, damping 0.1": dict(decay_rate=4.0, min_damping=0.1),
    "... and |s| <= 300 rad/s": dict(decay_rate=4.0, min_damping=0.1, max_frequency=300.0),
}
designs = {label: problem.design(**spec) for label, spec in specs.items()}
for label, d in designs.items():
    a = d.achieved
    print(f"{label:26s} decay {a['decay_rate']:5.2f} 1/s, damping {a['min_damping']:.3f}, "
          f"max |s| {a['max_frequency']:5.1f} rad/s, |v_pa| <= {a['peak_voltage_bound']:5.1f} V")

# %%
# The regions on log axes
# -----------------------
# On log axes of :math:`-\mathrm{Re}\,s` and :math:`\mathrm{Im}\,s` the decay
# requirement is a vertical line, the damping cone a line of slope one and the
# disc :math:`|s| \le r` a quarter circle. The admissible region is shaded;
# grey crosses are the open-loop poles, black dots the closed loop. From left
# to right: the first mode sits on the decay line, then the cone rotates the
# upper modes to damping 0.1, then the disc pulls the third mode down to 300 rad/s.
open_loop = np.linalg.eigvals(model.fast.A)
x, y = np.meshgrid(np.geomspace(0.1, 100, 300), np.geomspace(20, 700, 300))
fig, axes = plt.subplots(1, 3, figsize=(11, 3.8), sharey=True, layout="constrained")
for ax, (label, spec) in zip(axes, specs.items(), strict=True):
    cone = np.sqrt(1 - spec["min_damping"] ** 2) / spec["min_damping"]
    inside = (x >= spec["decay_rate"]) & (y <= cone * x)
    if "max_frequency" in spec:
        inside &= np.hypot(x, y) <= spec["max_frequency"]
        ax.plot(x[0], np.sqrt(np.clip(spec["max_frequency"] ** 2 - x[0] ** 2, 0, None)),
                "C2", label="disc")
    ax.contourf(x, y, inside, levels=[0.5, 1.5], colors=["#cfe8d8"])
    ax.axvline(spec["decay_rate"], color="C0", label="decay rate")
    ax.plot(x[0], cone * x[0], "C1", label="damping cone")
    for poles, style, name in ((open_loop, "x", "open loop"),
                               (designs[label].closed_loop_poles, "o", "closed loop")):
        up = poles[poles.imag > 0]
        ax.plot(-up.real, up.imag, style, color="0.5" if style == "x" else "k", label=name)
    ax.set(xscale="log", yscale="log", xlim=(0.1, 100), ylim=(20, 700), title=label,
           xlabel=r"decay rate $-\mathrm{Re}\,s$ [1/s]")
axes[0].set_yticks([20, 50, 100, 200, 500], ["20", "50", "100", "200", "500"])
axes[0].yaxis.set_minor_formatter(plt.NullFormatter())
axes[0].set_ylabel(r"damped frequency $\mathrm{Im}\,s$ [rad/s]")
axes[-1].legend(loc="lower right", fontsize="small")
plt.show()

# %%
# Asking for too much
# -------------------
# 8 1/s with damping 0.1 does not fit in 200 V. The error names the requirement
# to relax and, for each that would do on its own, a value that works.
try:
    problem.design(decay_rate=8.0, min_damping=0.1)
except smartbeam.DesignInfeasibleError as err:
    print(err)
