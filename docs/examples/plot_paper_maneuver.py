"""
The paper's maneuver, with and without the PZT loop
===================================================

The composite controller turns the hub 60° in 2 s along the quintic reference
of eq. (16): a sliding-mode law on the hub torque (slow loop) and an LMI-designed
state feedback on the PZT actuator (fast loop), both fed by sliding-mode
observers. :func:`smartbeam.report.run_paper_case` designs every gain on the 3-mode
model, closes the loop around a 10-mode plant at 10 kHz and runs the maneuver
twice: with the PZT loop and with the motor alone (see :ref:`theory-composite`
and :ref:`theory-simulation`).
"""

# %%
# Run the case
# ------------
# The two 5 s runs take about a second each; the gains come from the
# requirements in :data:`smartbeam.report.PAPER_DESIGN`.
import smartbeam
from smartbeam.report import plot_control_effort, plot_hub_angle, plot_tip_and_sensor

result = smartbeam.run_paper_case()
runs = result.metrics["runs"]
rows = [("max tracking error [deg]", "max_tracking_error_deg"),
        ("peak tip after t_f [mm]", "tip_peak_after_tf_mm"),
        ("RMS tip after t_f [mm]", "tip_rms_after_tf_mm"),
        ("tip decay rate [1/s]", "tip_decay_rate_per_s"),
        ("peak torque [N m]", "peak_torque_Nm"),
        ("peak PZT voltage [V]", "peak_voltage_V")]
print(f"{'':28s} {'with PZT':>10s} {'motor only':>11s}")
for label, key in rows:
    print(f"{label:28s} {runs['with_pzt'][key]:10.4g} {runs['without_pzt'][key]:11.4g}")

# %%
# Hub angle
# ---------
# The hub follows the reference to a few hundredths of a degree; the slow loop
# is the same in both runs. smartbeam's figure functions return a
# :class:`matplotlib.figure.Figure`; in a script, save it with ``fig.savefig``.
fig_angle = plot_hub_angle(result)

# %%
# Tip vibration with and without the PZT loop
# -------------------------------------------
# During the maneuver the tip lags behind the hub by the quasi-steady
# deflection, which is part of moving a flexible arm and which no controller
# should remove. The quintic reference is smooth, so little vibration is left
# after :math:`t_f` (dotted line) in either run. The log-scale envelope in the
# bottom panel shows the difference. The sliding-mode hub loop itself damps the
# first flexible mode well (the hub moves with it), but with the motor alone
# modes 2 and 3 keep only their structural damping, so the residual ends up
# decaying at about 0.6 1/s. With the PZT loop every design mode decays at its
# designed rate of a few 1/s, and the residual is several decades lower by the
# end of the run (``result.metrics["linearized"]`` has the closed-loop poles).
fig_tip = plot_tip_and_sensor(result)

# %%
# Control effort
# --------------
# The torque is essentially the rigid-body feed-forward
# :math:`M_{\theta\theta}\ddot\theta_d`. The PZT voltage stays far below its
# 200 V limit, which the LMI design guarantees for a much harsher initial set
# (the quasi-steady deflection at peak torque, released at once).
fig_effort = plot_control_effort(result)
