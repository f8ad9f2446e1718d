"""
Slow and fast sliding-mode observers
====================================

Only the hub angle (encoder) and the sensor voltage are measured. The slow
observer estimates the hub rate from the angle and the torque on the rigid
model; the fast observer estimates the elastic forces :math:`z` and their rates
from the sensor voltage on the fast model driven by the full torque and the PZT
voltage (see :ref:`theory-composite`). Both add a switching term along
:math:`P^{-1}C^T` to the LMI-designed linear injection, which keeps the decay
rate of the linear design.
"""

# %%
# Run the paper's case
# --------------------
# The 10-mode plant has seven modes the 3-mode observers do not know about:
# their contribution to the sensor voltage (spillover) is an unknown input.
import numpy as np

import smartbeam
from smartbeam.report import plot_fast_observer, plot_slow_observer

result = smartbeam.run_paper_case()
loop = result.loop
print("slow observer error poles [1/s]:", np.round(loop.slow_observer.error_poles, 2))
print("fast observer error poles [1/s]:", np.round(loop.fast_observer.error_poles, 1))
for key, value in result.metrics["runs"]["with_pzt"].items():
    if "observer" in key:
        print(f"{key:36s} {value:.3g}")

# %%
# Slow observer
# -------------
# The angle error stays well inside the boundary layer (1e-4 rad). The rate
# error peaks at :math:`t = 0` and :math:`t_f`, where the reference's jerk jumps
# and excites the flexible modes, whose reaction on the hub the rigid model
# lacks; it vanishes once the arm is at rest.
fig_slow = plot_slow_observer(result)

# %%
# Fast observer: first elastic force
# ----------------------------------
# The fast state :math:`z_{f,1}` (first elastic force minus its quasi-steady
# part) and its estimate, the error, and two zooms: the start of the maneuver
# and the stop at :math:`t_f`. The estimate follows the vibration closely; the
# error is largest at the two jerk jumps and carries a small bias during the
# maneuver, and it vanishes at rest.
fig_z = plot_fast_observer(result, "z_f1")

# %%
# Fast observer: its rate
# -----------------------
# The same for :math:`\varepsilon\dot z_{f,1}`, the state the paper's Fig. 8
# calls :math:`Z_4`.
fig_rate = plot_fast_observer(result, "eps_dz_f1")
