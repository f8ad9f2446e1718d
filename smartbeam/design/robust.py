"""Robust synthesis: one set of gains for every arm of a parameter box.

MATLAB's ``msfsyn`` designs a state feedback for a polytope of models with pole-region
LMIs and one common Lyapunov matrix; this module gives the fast-loop designs the same
for the arm. :func:`robust_polytope` writes every vertex of an
:class:`~smartbeam.design.uncertainty.UncertaintyBox` (and the nominal arm) in the
nominal design model's fast coordinates (:mod:`smartbeam.design.robust_models`);
:func:`~smartbeam.design_fast_feedback` and :func:`~smartbeam.design_fast_observer`
with ``uncertainty=`` impose every region LMI on every one of these models with a
common ``X`` (and ``Y = -K X``), so that:

* the closed loop ``A_i - B_i K`` (error dynamics ``A_i - L C_i``) of every model of
  the polytope -- every convex combination of the vertex models -- has its poles in
  the region, certified by ``V = x' X^-1 x``;
* the voltage bound holds on the invariant ellipsoid common to all of them, from the
  union of the vertices' maneuver initial sets.

The arm's model is not affine in the parameters, so an arm inside the box is close to,
not exactly in, the convex hull of the vertex models; :func:`check_interior` samples
interior arms and the designs add any point that breaks the promise to the polytope
and solve again (at most ``refine`` times). With ``lyapunov='vertex'`` the designs use
one Lyapunov matrix per model instead (the extended LMIs of
:mod:`smartbeam.design.extended_lmi`; see the theory page for what that buys).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .robust_models import VertexModel, fast_model_in, vertex_models
from .uncertainty import UncertaintyBox, apply_plant_values, uncertainty_box

__all__ = [
    "RobustPolytope",
    "check_interior",
    "robust_polytope",
]


@dataclasses.dataclass(frozen=True)
class RobustPolytope:
    """The models a robust fast-loop design must serve.

    Attributes
    ----------
    box : UncertaintyBox
    models : tuple of VertexModel
        The nominal model first, then one per vertex (and extra points).
    """

    box: UncertaintyBox
    models: tuple

    def feedback_pairs(self):
        """``(A_i, B_v,i)`` of every model but the nominal."""
        return tuple((m.A, m.B_v) for m in self.models[1:])

    def observer_pairs(self):
        """``(A_i, C_i)`` of every model but the nominal."""
        return tuple((m.A, m.C) for m in self.models[1:])

    def maneuver_set(self, peak_acceleration):
        """Union of every model's maneuver initial set (fast states ``-+ z_s`` of the
        torque ``M_tt,i * peak_acceleration``), as columns."""
        cols = []
        for m in self.models:
            z = m.quasi_steady_gain * (m.slow_inertia * peak_acceleration)
            n = z.size
            cols += [np.r_[z, np.zeros(n)], np.r_[-z, np.zeros(n)]]
        return np.column_stack(cols)

    def with_points(self, model, points):
        """The polytope with the models of further parameter points added."""
        params = model.arm.params
        extra = tuple(fast_model_in(model, apply_plant_values(params, p), p) for p in points)
        return RobustPolytope(self.box, self.models + extra)

    @property
    def n_models(self) -> int:
        return len(self.models)


def robust_polytope(model, uncertainty):
    """The :class:`RobustPolytope` of a box about ``model``'s arm.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The nominal design model.
    uncertainty : mapping, UncertaintyBox or RobustPolytope
        ``name -> (low, high)``; a polytope is returned as it is.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> robust_polytope(model, {"tip_mass": (0.0, 0.2)}).n_models   # nominal + 2 vertices
    3
    """
    if isinstance(uncertainty, RobustPolytope):
        return uncertainty
    box = uncertainty_box(uncertainty, model.arm.params)
    return RobustPolytope(box, tuple(vertex_models(model, box)))


def check_interior(model, polytope, closed_loop, spec, *, n=24, seed=0):
    """Arms inside the box whose closed loop misses the region: ``[(values, achieved)]``.

    Parameters
    ----------
    model : TwoTimeScaleModel
    polytope : RobustPolytope
    closed_loop : callable
        ``VertexModel -> closed-loop matrix`` (``A - B_v K`` or ``A - L C``).
    spec : dict
        ``decay_rate``, ``min_damping``, ``max_frequency`` (None for absent).
    n : int, optional
        Random interior points, plus the centre and the face centres.

    Returns
    -------
    list of (dict, dict)
        The failing points, worst decay first.
    """
    box = polytope.box
    params = model.arm.params
    pts = [box.center()]
    for j in box.free:
        for end in (0.0, 1.0):
            u = np.full(box.dim, 0.5)
            u[j] = end
            pts.append(box.point(u))
    pts += box.sample(n, seed=seed)
    failing = []
    for values in pts:
        vm: VertexModel = fast_model_in(model, apply_plant_values(params, values), values)
        poles = np.linalg.eigvals(closed_loop(vm))
        mod = np.abs(poles)
        ach = {"decay_rate": float(-np.max(poles.real)),
               "min_damping": float(np.min(-poles.real / np.where(mod > 0, mod, 1.0))),
               "max_frequency": float(np.max(mod))}
        tol = 1e-6
        bad = (spec.get("decay_rate") is not None
               and ach["decay_rate"] < spec["decay_rate"] * (1 - tol)) or \
              (spec.get("min_damping") is not None
               and ach["min_damping"] < spec["min_damping"] - tol) or \
              (spec.get("max_frequency") is not None
               and ach["max_frequency"] > spec["max_frequency"] * (1 + tol))
        if bad:
            failing.append((values, ach))
    return sorted(failing, key=lambda p: p[1]["decay_rate"])
