"""
Slow observers compared: boundary layer against super-twisting
==============================================================

The slow observer estimates the hub rate from the encoder angle on the rigid model
:math:`\\ddot\\theta = \\tau/M_{\\theta\\theta}`; what the model lacks (the flexible
modes' reaction on the hub, a disturbance torque, a payload) is its unknown
acceleration. Two observers are compared on the paper's case (3 design modes, 10-mode
plant, 10 kHz; see :ref:`theory-observers`):

* **linear + boundary layer** (:class:`~smartbeam.loop.SlidingModeObserver`, the
  default): linear injection, plus a switching term that is linear inside its 1e-4 rad
  boundary layer. Under a constant unknown acceleration :math:`f` its rate error settles
  at :math:`l_1 f / l_2`, not zero.
* **super-twisting** (:class:`~smartbeam.loop.SuperTwistingObserver`): a second-order
  sliding mode, exact in finite time for :math:`|f| \\le L`, with Levant's gains
  :math:`k_1 = 1.5\\sqrt L`, :math:`k_2 = 1.1 L` and :math:`L` from the sliding-mode
  design's bounds.

The numbers come from :func:`smartbeam.studies.compare_observers`; the figure is
:func:`smartbeam.studies.plot_observer_comparison`.
"""

# %%
# Run both observers in four cases
# --------------------------------
# The nominal plant, a 50 g payload the design does not know, a constant 0.05 N m hub
# torque from 2.5 s, and a 4096-line encoder (quantised angle). Eight 5 s runs.
import warnings

import smartbeam
from smartbeam.studies import compare_observers, plot_observer_comparison

with warnings.catch_warnings():
    # the paper's slow observer breaks the time-scale rule (theory page): known, shown below
    warnings.simplefilter("ignore", smartbeam.ObserverTimeScaleWarning)
    loop = smartbeam.paper_loop()
result = compare_observers(loop)
k1, k2 = result.gains
print(f"L = {result.acceleration_bound:.3f} rad/s^2, k1 = {k1:.3f}, k2 = {k2:.3f}")

# %%
# The numbers
# -----------
# Rate-estimation error (RMS over the run), residual vibration (tip RMS after
# :math:`t_f`) and chattering: the total variation of :math:`v_{pa}` and of
# :math:`\tau` after :math:`t_f` (the sum of their sample-to-sample jumps).
names = ("rate_error_rms", "tip_rms_after_tf_mm", "v_pa_total_variation_after_tf",
         "tau_total_variation_after_tf")
print(f"{'case':13s} {'observer':15s} " + " ".join(f"{n[:22]:>23s}" for n in names))
for case, per in result.metrics.items():
    for observer, row in per.items():
        print(f"{case:13s} {observer:15s} " + " ".join(f"{row[n]:23.4g}" for n in names))

# %%
# What the comparison shows
# -------------------------
# The super-twisting observer's rate error is one to two orders of magnitude smaller in
# the nominal, payload and disturbance cases, and under the constant disturbance it
# settles in Levant's band :math:`O(L\,\Delta t)` where the linear observer keeps
# :math:`l_1 f/l_2`. But the estimate is exact *because* ``sign(e)`` switches at every
# sample: that switching reaches the torque through the sliding-mode law and the PZT
# voltage through the quasi-steady term, so :math:`v_{pa}` and :math:`\tau` chatter
# about ten and a hundred times more after :math:`t_f`, and the residual tip vibration is
# not better (worse in three cases of four). With the quantised encoder the sign switches
# on the quantisation noise: its RMS rate error is then close to the linear observer's and
# its peak larger, while the linear observer, whose 1e-4 rad boundary layer is narrower
# than one encoder count, chatters as much (more, in :math:`v_{pa}`). The linear observer
# also linearises (the loop is certified), runs in the batched kernel and exports; the
# super-twisting one does none of these. **The default stays the linear + boundary-layer observer.**
fig = plot_observer_comparison(result)

# %%
# The timing options
# ------------------
# The same loop's slowest linearised pole (the plant's fourth mode, near 117 Hz) for each
# computation delay and observer form (:func:`smartbeam.studies.observer_timing_margins`).
from smartbeam.studies import observer_timing_margins  # noqa: E402

for (delay, form), row in observer_timing_margins(loop, near=117.0).items():
    print(f"delay {delay}, {form:9s}: slowest decay {row['slowest_decay']:.3f} 1/s, "
          f"117 Hz pole damping {row['near_damping']:.5f}")
