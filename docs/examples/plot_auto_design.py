"""
Automatic design on arms that are not the paper's
=================================================

:func:`smartbeam.auto_design` searches the design choices (design-model modes,
bandwidth, pole region, observer rates, nominal or box-wide observer and sliding
surface) for the best design certified over the arm's real variations: linearised at
every vertex of the uncertainty box and at interior points, then by nonlinear runs of
the maneuver at the box's worst points. When nothing certifies it names the physical
limit and the smallest change that works, each confirmed by a search. Two arms: one
where the search certifies a design, one where it names the limit. (The searches here
are kept short for the docs: a 6-mode validation plant, up to 3 and 2 design modes.)
"""

# %%
# A 1.0 m aluminium arm with a 0.2 kg payload: certified
# ------------------------------------------------------
# PZT-5H-like patches (80 x 40 x 0.5 mm at 20 mm), a 5 N m motor, 150 V, 90 degrees in
# 3 s. The default requirements derive everything from the arm; the box is payload
# 0-0.2 kg, hub inertia and E +-10 %, d31 +-20 %, modal damping x0.5-2. The table lists
# every candidate and why it failed; the targets the patch cannot reach over the box are
# relaxed and reported.
import dataclasses
import warnings

import numpy as np
from matplotlib.figure import Figure

import smartbeam
from smartbeam.design.uncertainty import apply_plant_values

warnings.simplefilter("ignore")
paper = smartbeam.ArmParameters.paper()
patch = dataclasses.replace(paper.actuator, start=0.02, length=0.08, width=0.04,
                            thickness=0.5e-3, youngs_modulus=63e9, density=7500.0,
                            d31=-274e-12, permittivity=3.0e-8)
arm = smartbeam.ArmParameters(
    beam=smartbeam.Beam(length=1.0, width=0.05, thickness=0.004, youngs_modulus=70e9,
                        density=2700.0),
    hub_inertia=0.2, tip_mass=0.2, tip_inertia=1e-4, actuator=patch,
    sensor=dataclasses.replace(patch, face="bottom"), voltage_limit=150.0)
move = smartbeam.QuinticTrajectory.from_degrees(0.0, 90.0, 3.0)
result = smartbeam.auto_design(arm, smartbeam.DesignRequirements(maneuver=move),
                               plant_modes=6, max_modes=3, interior_points=2,
                               time_budget=15.0)
print(result)
print(result.table_text())

# %%
# The worst-case responses
# ------------------------
# The hub angle and the PZT voltage of the certified design at the nominal arm and at
# the box's worst points (the nonlinear runs of the certification).
design, req = result.design, result.design.requirements
fig = Figure(figsize=(8, 5), layout="constrained")
ax_theta, ax_v = fig.subplots(2, 1, sharex=True)
points = [("nominal", {})] + [(f"worst {i + 1}", run["point"])
                              for i, run in enumerate(result.nonlinear)]
for label, values in points:
    loop = smartbeam.build_loop(design, arm, plant_modes=6, certify="off",
                                plant_params=apply_plant_values(arm, values))
    resp = loop.simulate(move, move.t_f + req.settling_time + 1.0, output_rate=500.0)
    ax_theta.plot(resp.time, np.degrees(resp.outputs["theta"]), label=label)
    ax_v.plot(resp.time, resp.outputs["v_pa"], label=label)
ax_theta.plot(resp.time, np.degrees(resp.outputs["theta_d"]), "k:", label="theta_d")
ax_theta.set_ylabel("hub angle theta [deg]")
ax_v.set_ylabel("PZT voltage v_pa [V]")
ax_v.set_xlabel("time [s]")
ax_theta.legend(fontsize="small")

# %%
# A 0.58 m steel arm with a small patch: the limit, and the change that works
# -----------------------------------------------------------------------------
# A stiff steel beam (40 x 2.25 mm) with 30 mm patches at 0.116 m, 84 degrees in 0.6 s.
# Within 200 V the patch damps the first flexible mode to a damping ratio below 0.01 at
# the box's worst arm, and the move needs nearly all of the 5 N m motor at the heaviest
# arm: the hub torque has no room left to damp the vibration this fast move leaves at
# every corner of the box. (The same arm flying the move in 0.89 s is certified: the
# search's fast slow observer lets the hub torque damp mode 1.) The error names the
# limits with their numbers and the change that works -- a slower move -- confirmed by
# its own search.
small = dataclasses.replace(paper.actuator, start=0.116, length=0.03, width=0.04,
                            thickness=0.5e-3)
steel = smartbeam.ArmParameters(
    beam=smartbeam.Beam(length=0.58, width=0.04, thickness=0.00225, youngs_modulus=200e9,
                        density=7850.0),
    hub_inertia=0.083, tip_mass=0.059, actuator=small,
    sensor=dataclasses.replace(small, face="bottom"), torque_limit=5.0)
fast_move = smartbeam.QuinticTrajectory.from_degrees(0.0, 84.0, 0.6)
try:
    smartbeam.auto_design(steel, smartbeam.DesignRequirements(maneuver=fast_move),
                          plant_modes=6, max_modes=2, interior_points=2, time_budget=8.0)
except smartbeam.NoCertifiedDesignError as err:
    for item in err.limits.values():
        print("limit:", item["text"])
    for change in err.changes:
        print(f"what works: {change['text']} (certified, worst decay "
              f"{change['worst_decay']:.3g} 1/s)")
