"""
The sliding-mode claim, tested
==============================

Inside the boundary layer the tracking error obeys ``|e| <= alpha / lambda``
once the sliding variable has reached it, for every inertia error and
disturbance the switching gain was designed for
(:func:`smartbeam.design.design_sliding_surface`). This example measures the
tracking error on the 10-mode plant as the boundary layer, the payload and
the disturbance torque change, and draws the bound the theory predicts.
"""

# %%
from smartbeam.studies import plot_sliding_mode_study, sliding_mode_study

study = sliding_mode_study(t_end=3.0)
fig = plot_sliding_mode_study(study)

# %%
# Inside the design assumptions (inertia error up to 10 %, disturbance up to
# 0.05 N m) the bound holds with a wide margin; a disturbance larger than the
# switching gain breaks it, as the reaching condition predicts.
