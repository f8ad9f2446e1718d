"""
Alternative fast-loop controllers
=================================

The paper's PD on the estimated fast state against the vibration controllers
of its literature review — positive position feedback (PPF), strain-rate
feedback (SRF), an LQR on the fast model — and no PZT control, all with the
same sliding-mode hub loop, maneuver and 10-mode plant, nominal and with a
±20 % error in the beam modulus.
"""

# %%
# Run the comparison
# ------------------
# PPF and SRF are output-feedback compensators on the collocated sensor; each
# is tuned on the design model and then backed off until the 10-mode loop is
# stable (SRF at full gain destabilises the unmodelled modes).
from smartbeam.studies import (
    compare_controllers,
    comparison_table,
    plot_comparison,
    plot_sensitivity,
)

result = compare_controllers(t_end=4.0)
print(comparison_table(result))

# %%
# Residual vibration and effort
# -----------------------------
# PPF feeds back the quasi-static strain of the maneuver as well, so it spends
# voltage fighting the deflection that moving a flexible arm needs.
fig_compare = plot_comparison(result)

# %%
# Sensitivity to a modulus error
# ------------------------------
fig_sensitivity = plot_sensitivity(result)
