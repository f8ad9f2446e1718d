"""Shared by the robust-design tests: the box they use and its interior arms, and the
pole-region metrics of a set of poles computed with numpy (not with smartbeam's own
check)."""

import numpy as np

from smartbeam import ArmParameters
from smartbeam.design.robust_models import fast_model_in
from smartbeam.design.uncertainty import apply_plant_values, uncertainty_box

P = ArmParameters.paper()
SMALL_BOX = {"tip_mass": (0.0, 0.1), "hub_inertia": (0.08, 0.15)}


def interior_models(model, box, n, seed):
    """Fast models of ``n`` random arms inside ``box``, in ``model``'s coordinates."""
    box = uncertainty_box(box, P)
    return [fast_model_in(model, apply_plant_values(P, v), v) for v in box.sample(n, seed)]


def region(poles):
    """(decay rate, minimum damping, largest |s|) of the poles."""
    mod = np.abs(poles)
    return float(-np.max(poles.real)), float(np.min(-poles.real / mod)), float(np.max(mod))
