"""Robust analysis over a box of plant parameters: worst decay, stability margin, spillover.

:func:`robust_analysis` answers, for one design (or loop) and an
:class:`~smartbeam.design.uncertainty.UncertaintyBox`, what MATLAB's ``robstab`` and
``wcgain`` answer for an uncertain model -- computed on the sampled-data loop
linearised inside its boundary layers (:meth:`SampledLoop.linearized_poles`), with
the validation plant rebuilt at every parameter point:

* **worst decay rate** over the box: the *worst case found* (an upper bound: a point of
  the box where the loop decays that slowly) and a *Lipschitz estimate* of the lower
  bound over the whole box (an estimate, not a guarantee: see below); the values of the
  worst case and the plant mode its slowest pole belongs to;
* **stability margin**: how far the box can be scaled about the nominal point,
  ``nominal + s (box - nominal)``, before the loop goes unstable -- an upper bound
  (a destabilising point found, with its values) and a Lipschitz estimate of the lower
  bound;
* **maneuver peaks** at the worst case: peak PZT voltage and hub torque of the
  maneuver, beside the nominal ones;
* **spillover**: the decay rate at the nominal point, the worst case and the
  weakest vertices with 10, 20 and 30 plant modes.

How the bounds are obtained (see the theory page). The decay rate ``f(u)`` over the
normalised box ``u in [0, 1]^d`` is searched by a Lipschitz branch and bound of the
DIRECT kind: cells are trisected along the axis that contributes most to their bound,
each cell's centre is evaluated and the cell's lower bound is
``f(centre) - sum_i L_i h_i`` (``h_i`` the cell's half widths). The constants ``L_i``
are estimated from the evaluated points: the largest difference quotient along axis
``i`` between a cell's centre and its children's, times a safety factor (default 2).
The search refines the cell of the lowest bound until the gap between the bound and
the worst case found is below the tolerance or the evaluation budget is spent; the
vertices are evaluated too, and a compass search from the worst point sharpens the
worst case. The lower estimate would be a bound *if* the decay rate changed along each
axis no faster than the estimated constants; nothing proves that (the real part of a
pair of poles that meet on the real axis has an infinite slope there, and the slopes are
measured, not bounded), so it is reported as an estimate
(``RobustReport.decay_lower_estimate``). The slopes can be missed: for the robust design
of the default box the decay rate's slope along the payload at (hub 0.05 kg m^2, no
payload, E +20 %) is 14.9 1/s per box width, against an estimated 7.44 (safety factor
included). On a test set of 24 sub-boxes of the default box
(``benchmarks/bench_robust_estimate.py``) the estimate stayed below the worst case a
dense grid and a compass search found on every box (:data:`ESTIMATE_FAILURES`: 0 of 24).
The worst case found is exact: the loop at those values decays at that rate.

The margin: rays from the nominal point through the worst case and the weakest
vertices are followed outwards (steps of 1.5, then bisection) until the decay rate
changes sign; the first crossing is the upper bound, and the values just beyond it
(decay rate below ``-instability_tolerance``) are reported as destabilising. The lower
estimate is a second branch and bound over the largest box searched: every cell whose
Lipschitz estimate is positive is taken as stable, and the margin is estimated as the box
scale of the nearest cell not so taken (an estimate for the same reason).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
import warnings

import numpy as np

from .. import _json, _validate
from .._validate import integer
from ..design.uncertainty import (
    UNCERTAIN_PARAMETERS,
    UncertaintyBox,
    apply_plant_values,
    default_uncertainty,
    plant_values,
    uncertainty_box,
)
from ..exceptions import ParameterWarning
from ..loop.base import SampledLoop
from ..loop.certify import certify_loop, check_certificates
from ..loop.factory import build_loop
from ..loop.layout import DEFAULT_SAMPLE_RATE
from ..loop.metrics import response_metrics
from ..model.arm import FlexibleArm
from ..model.parameters import ArmParameters
from ..model.shapes import MAX_MODES
from ..trajectory import QuinticTrajectory

__all__ = [
    "ESTIMATE_FAILURES",
    "RobustReport",
    "robust_analysis",
]

#: Of the 24 boxes of ``benchmarks/bench_robust_estimate.py``'s test set, those where the
#: Lipschitz estimate of the worst decay rate lay above the worst case a dense search
#: found (the estimate failed as a bound).
ESTIMATE_FAILURES = 0

#: Mode counts of the spillover check.
SPILLOVER_MODES = (10, 20, 30)


# ------------------------------------------------------------------ evaluation
class _Evaluator:
    """Decay rate of the linearised loop at parameter points (cached, counted)."""

    def __init__(self, loop, base, box, plant_modes, sample_rate):
        self.loop = loop
        self.base = base
        self.box = box
        self.plant_modes = int(plant_modes)
        self.sample_rate = float(sample_rate)
        self.cache = {}
        self.points = []  # (u, decay)
        self._arrays = None
        self.n_evaluations = 0

    def values(self, u):
        return self.box.point(u)

    def arrays(self):
        """The evaluated points and values as arrays (cached until the next point)."""
        if self._arrays is None or len(self._arrays[1]) != len(self.points):
            self._arrays = (np.array([u for u, _ in self.points]),
                            np.array([v for _, v in self.points]))
        return self._arrays

    def cached_value(self, u):
        """The decay rate of a point already evaluated, or None (nothing is evaluated)."""
        hit = self.cache.get(tuple(np.round(np.asarray(u, dtype=float), 12)))
        return None if hit is None else hit[0]

    def cached_poles(self, u):
        """Poles of an evaluated point (evaluating it if needed)."""
        self(u)
        return self.cache[tuple(np.round(np.asarray(u, dtype=float), 12))][1]

    def loop_at(self, values, plant_modes=None, sample_rate=None):
        n = self.plant_modes if plant_modes is None else int(plant_modes)
        rate = self.sample_rate if sample_rate is None else float(sample_rate)
        with warnings.catch_warnings():  # robust_analysis warned about the box's ends
            warnings.simplefilter("ignore", ParameterWarning)
            plant = FlexibleArm(apply_plant_values(self.base, values), n)
        if rate == self.loop.sample_rate:  # the plant alone: the loop's fast channel is kept
            return self.loop.replace(plant=plant)
        return self.loop.replace(plant=plant, sample_rate=rate)

    def poles(self, values, plant_modes=None, sample_rate=None):
        return self.loop_at(values, plant_modes, sample_rate).linearized_poles()

    def __call__(self, u, *, record=True):
        u = np.asarray(u, dtype=float)
        key = tuple(np.round(u, 12))
        if key in self.cache:
            return self.cache[key][0]
        poles = self.poles(self.values(u))
        value = float(-np.max(poles.real))
        self.cache[key] = (value, poles)
        self.n_evaluations += 1
        if record:
            self.points.append((u.copy(), value))
        return value


def _valid(base, values):
    try:
        apply_plant_values(base, values)
    except ValueError:
        return False
    return True


# ------------------------------------------------------------ branch and bound
class _BranchAndBound:
    """Lipschitz branch and bound (DIRECT-like trisection) of ``f`` over a box.

    ``lo``, ``hi``: the box in normalised coordinates; ``axes``: the free axes (the
    others stay at ``lo``). Every cell has a centre, half widths, the value at its
    centre and local slope estimates: along axis j, the larger of the difference
    quotients measured when the cell and its parent were split along j (the finest
    two scales seen); along an axis its ancestry was never split along, the largest
    slope measured anywhere. A cell's bound ``f(c) - safety * sum_j slope_j h_j`` is
    then checked against every evaluated point inside the cell: where a point lies
    below it the slopes are raised until it does not, and the bound never exceeds
    the lowest value evaluated in the cell.
    """

    def __init__(self, f, lo, hi, axes, *, safety):
        self.f = f
        self.axes = list(axes)
        self.safety = float(safety)
        d = len(lo)
        c = 0.5 * (np.asarray(lo, dtype=float) + np.asarray(hi, dtype=float))
        h = 0.5 * (np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float))
        self.centers = [c]
        self.half = [h]
        self.values = [f(c)]
        self.slopes = [np.zeros(d)]  # finest measurement along each axis
        self.parent_slopes = [np.zeros(d)]  # the one before
        self.known = [np.zeros(d, dtype=bool)]
        self.max_slopes = np.zeros(d)
        self._bounds = [None]

    def _slopes(self, i):
        sl = np.maximum(self.slopes[i], self.parent_slopes[i])
        return np.where(self.known[i], sl, self.max_slopes)

    def _bound(self, i):
        if self._bounds[i] is not None:
            return self._bounds[i]
        c, h, v = self.centers[i], self.half[i], self.values[i]
        sl = self._slopes(i)
        pts, vals = self.f.arrays()
        du = np.abs(pts - c)
        inside = np.all(du <= h + 1e-12, axis=1)
        du, vals = du[inside], vals[inside]
        lowest = min(v, float(vals.min())) if vals.size else v
        steep = vals < v - du @ sl
        for k in np.nonzero(steep)[0]:  # steeper than the estimate: raise it
            if vals[k] < v - float(du[k] @ sl):
                q = (v - vals[k]) / float(np.sum(du[k]))
                sl = np.where(du[k] > 1e-12, np.maximum(sl, q), sl)
        bound = min(v - self.safety * float(sl @ h), lowest)
        self._bounds[i] = bound
        return bound

    def refresh(self):
        """Recompute every bound (after points were added outside the splits)."""
        self._bounds = [None] * len(self.values)

    def lower_bounds(self):
        return np.array([self._bound(i) for i in range(len(self.values))])

    def splittable(self, i):
        return any(self.half[i][j] > 1e-6 for j in self.axes)

    def split(self, i, axis=None):
        """Trisect cell ``i`` (along ``axis``, default the one of largest slope_j h_j)."""
        c, h, v = self.centers[i], self.half[i], self.values[i]
        if axis is None:
            sl = self._slopes(i)
            cand = [j for j in self.axes if h[j] > 1e-6]
            unknown = [j for j in cand if not self.known[i][j]]
            pool = unknown or cand
            axis = max(pool, key=lambda j: (sl[j] * h[j], h[j]))
        step = 2.0 * h[axis] / 3.0
        new_h = h.copy()
        new_h[axis] = h[axis] / 3.0
        values = []
        for sign in (-1.0, 1.0):
            cc = c.copy()
            cc[axis] += sign * step
            values.append(self.f(cc))
        q = max(abs(values[0] - v), abs(values[1] - v)) / step
        own, parent, known = self.slopes[i].copy(), self.parent_slopes[i].copy(), \
            self.known[i].copy()
        parent[axis] = own[axis] if known[axis] else q
        own[axis] = q
        known[axis] = True
        for k, sign in enumerate((-1.0, 1.0)):
            cc = c.copy()
            cc[axis] += sign * step
            self.centers.append(cc)
            self.half.append(new_h.copy())
            self.values.append(values[k])
            self.slopes.append(own.copy())
            self.parent_slopes.append(parent.copy())
            self.known.append(known.copy())
            self._bounds.append(None)
        self.half[i], self.slopes[i], self.parent_slopes[i], self.known[i] = \
            new_h, own, parent, known
        grew = q > self.max_slopes[axis]
        self.max_slopes[axis] = max(self.max_slopes[axis], q)
        self._bounds[i] = None  # the new points lie in the three cells of the split
        if grew:
            self.refresh()  # cells with unknown slopes use the global maximum
        return axis

    def split_all_axes(self, i=0):
        for axis in self.axes:
            self.split(i, axis)


def _worst_decay(f, box_dim, axes, *, budget, safety, tolerance):
    """Branch and bound for the minimum of f over [0, 1]^d -> (bb, vertex values)."""
    lo, hi = np.zeros(box_dim), np.ones(box_dim)
    hi[[j for j in range(box_dim) if j not in axes]] = 0.0
    bb = _BranchAndBound(f, lo, hi, axes, safety=safety)
    bb.split_all_axes(0)
    while f.n_evaluations < budget:
        lb = bb.lower_bounds()
        best = min(v for _, v in f.points)
        order = np.argsort(lb)
        if best - lb[order[0]] <= tolerance * max(1.0, abs(best)):
            break
        i = next((int(k) for k in order if bb.splittable(int(k))), None)
        if i is None:
            break
        bb.split(i)
    return bb


def _compass(f, u0, axes, *, step=0.125, min_step=1e-2, max_evals=40):
    """Compass search for the minimum of f on [0, 1]^d from u0 (bounded cost)."""
    u, fu = np.asarray(u0, dtype=float).copy(), f(u0)
    used = 0
    while step >= min_step and used < max_evals:
        improved = False
        for j in axes:
            for sign in (-1.0, 1.0):
                v = u.copy()
                v[j] = min(1.0, max(0.0, v[j] + sign * step))
                if np.array_equal(v, u):
                    continue
                fv = f(v)
                used += 1
                if fv < fu:
                    u, fu, improved = v, fv, True
                    break
            if improved or used >= max_evals:
                break
        if not improved:
            step /= 2.0
    return u, fu


# ---------------------------------------------------------------------- margin
def _scale_of(v, n, axes):
    """Box scale s with v on the boundary of n + s ([0,1]^d - n) (normalised coords)."""
    s = 0.0
    for j in axes:
        d = v[j] - n[j]
        if abs(d) < 1e-12:
            continue
        room = (1.0 - n[j]) if d > 0 else n[j]
        if room <= 1e-12:
            return math.inf
        s = max(s, abs(d) / room)
    return s


def _cell_scale(c, h, n, axes):
    """Smallest box scale of any point of the cell [c - h, c + h]."""
    nearest = np.clip(n, c - h, c + h)
    return _scale_of(nearest, n, axes)


def _valid_scale(base, box, n, direction, s_max):
    """Largest s <= s_max with n + s direction a valid arm (normalised coordinates)."""
    def ok(s):
        return _valid(base, box.point(n + s * direction))
    if ok(s_max):
        return s_max
    lo, hi = 0.0, s_max
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo * (1 - 1e-9)


def _ray_crossing(f, n, direction, f_one, s_valid, *, instability_tolerance):
    """Follow n + s direction from s = 1: (crossing scale or None, destabilising point,
    its decay, the (s, decay) samples)."""
    samples = [(0.0, f(n)), (1.0, f_one)]
    s_ok, s_bad = (0.0, 1.0) if f_one <= 0 else (1.0, None)
    s = 1.0
    while s_bad is None and s < s_valid:
        s = min(1.5 * s, s_valid)
        fs = f(n + s * direction)
        samples.append((s, fs))
        if fs <= 0:
            s_bad = s
        else:
            s_ok = s
    if s_bad is None:
        return None, None, math.nan, samples
    for _ in range(10):
        if s_bad - s_ok <= 2e-3 * s_bad:
            break
        mid = 0.5 * (s_ok + s_bad)
        fm = f(n + mid * direction)
        samples.append((mid, fm))
        s_ok, s_bad = (s_ok, mid) if fm <= 0 else (mid, s_bad)
    crossing = s_bad
    s, fs = s_bad, f(n + s_bad * direction)
    for _ in range(12):  # just beyond the crossing, clearly unstable
        if fs <= -instability_tolerance or s >= s_valid:
            break
        s = min(s * 1.02 + 1e-3, s_valid)
        fs = f(n + s * direction)
        samples.append((s, fs))
    return crossing, n + s * direction, fs, sorted(samples)


def _cell_max_scale(c, h, n, axes):
    """Largest box scale of any point of the cell [c - h, c + h]."""
    far = np.where(np.abs(c - h - n) > np.abs(c + h - n), c - h, c + h)
    return _scale_of(far, n, axes)


def _margin_lower_bound(f, n, domain_lo, domain_hi, axes, s_upper, *, budget, safety,
                        certified_scale=0.0):
    """Branch and bound certifying stability: lower bound on the margin. Cells inside
    the box of scale ``certified_scale`` are already certified (by the worst-decay
    search)."""
    bb = _BranchAndBound(f, domain_lo, domain_hi, axes, safety=safety)
    start = f.n_evaluations
    bb.split_all_axes(0)

    def lower():
        lb = bb.lower_bounds()
        return [(max(_cell_scale(c, h, n, axes), certified_scale)
                 if b <= 0 and _cell_max_scale(c, h, n, axes) > certified_scale else math.inf)
                for c, h, b in zip(bb.centers, bb.half, lb, strict=True)]

    while f.n_evaluations - start < budget:
        scales = lower()
        i = int(np.argmin(scales))
        if not math.isfinite(scales[i]) or scales[i] >= s_upper * (1 - 1e-3) \
                or not bb.splittable(i):
            break
        bb.split(i)
    return min(min(lower()), s_upper), bb


# ---------------------------------------------------------------------- report
@dataclasses.dataclass(frozen=True)
class RobustReport:
    """The answers of :func:`robust_analysis` (see its module for how they are obtained).

    Attributes
    ----------
    uncertainty : UncertaintyBox
        The box analysed.
    nominal : dict
        The nominal values of the box's parameters.
    nominal_decay : float
        Decay rate [1/s] of the linearised loop at the nominal point.
    decay_lower_estimate : float
        Lipschitz estimate of a lower bound on the worst decay rate over the box [1/s]:
        not a guarantee (module notes; ``decay_lower_bound`` is its deprecated name).
    decay_upper_bound : float
        The worst case found [1/s], reached at ``worst_case``: an upper bound on the
        worst decay rate (exact at that point).
    worst_case : dict
        Parameter values of the worst case found.
    worst_case_pole : complex
        Its slowest pole [1/s].
    worst_case_mode : int or None
        The plant mode (1 = first flexible) nearest to that pole, None if real.
    lipschitz : dict
        Estimated (measured, not proved) Lipschitz constant of the decay rate along each
        parameter [1/s per unit of the parameter], safety factor included.
    margin : dict
        ``lower`` (a Lipschitz estimate), ``upper`` (a destabilising scale found): the box
        scale at which the loop goes unstable (``upper`` is ``inf`` if no instability
        was found up to
        ``max_scale``); ``destabilizing``: values at which the loop is unstable (or
        None); ``destabilizing_decay``: its decay rate (< 0); ``limited_by``: why the
        search stopped ('instability', 'validity of <name>' or 'max_scale');
        ``ray``: the (scale, decay) samples along the destabilising ray.
    maneuver : dict
        ``nominal`` and ``worst_case``: ``peak_voltage_V`` and ``peak_torque_Nm`` of
        the maneuver (simulated to ``t_end = t_f + 3 s``) and its nonlinear story:
        ``sigma_outside_after_tf_s`` (time sigma spends outside the boundary layer after
        t_f), ``sigma_outside_at_end``, ``max_tracking_error_after_tf_rad``,
        ``final_tracking_error_rad``, ``reaching`` and ``tracking_bound`` (the verdicts of
        :func:`~smartbeam.loop.check_certificates`: whether the reaching condition's
        assumptions -- plant inertia against the design's uncertainty, reaction torque
        against the disturbance bound -- hold) and ``reaching_assumptions`` (each with its
        ``value``, ``limit`` and ``met``); and the loop's ``voltage_limit`` and
        ``torque_limit``.
    spillover : list of dict
        Per plant mode count: ``plant_modes``, ``sample_rate``, ``nominal_decay``,
        ``worst_case_decay`` (at the worst case found with ``plant_modes``),
        ``min_decay`` and ``min_values`` (the weakest of the points checked).
    vertices : list of dict
        Each vertex's ``values``, ``decay`` and continuous-time ``poles``.
    evaluations : dict
        ``points`` (values of every parameter point evaluated, one list per name)
        and ``decay``.
    settings : dict
        The arguments of the analysis.
    timing : dict
        ``total_s`` (wall clock), ``cpu_s`` (this process's CPU time), ``n_evaluations``.

    See Also
    --------
    robust_analysis : computes the report.

    Examples
    --------
    >>> import smartbeam
    >>> report = smartbeam.robust_analysis(
    ...     smartbeam.paper_loop(plant_modes=4, sample_rate=2000.0), budget=10, margin=False,
    ...     uncertainty={"hub_inertia": (0.08, 0.3)}, spillover_modes=(), maneuver=False)
    >>> str(report).splitlines()[0]
    'Robust analysis over hub_inertia in [0.08, 0.3]'
    """

    uncertainty: UncertaintyBox
    nominal: dict
    nominal_decay: float
    decay_lower_estimate: float
    decay_upper_bound: float
    worst_case: dict
    worst_case_pole: complex
    worst_case_mode: int | None
    lipschitz: dict
    margin: dict
    maneuver: dict
    spillover: list
    vertices: list
    evaluations: dict
    settings: dict
    timing: dict

    @property
    def worst_decay(self):
        """(lower estimate, worst case found) of the worst decay rate [1/s]."""
        return self.decay_lower_estimate, self.decay_upper_bound

    @property
    def decay_lower_bound(self):
        """Deprecated name of :attr:`decay_lower_estimate` (it is an estimate)."""
        warnings.warn("RobustReport.decay_lower_bound is deprecated: the value is an "
                      "estimate, use decay_lower_estimate", FutureWarning, stacklevel=2)
        return self.decay_lower_estimate

    def to_dict(self):
        """JSON-ready dict (``format`` 'smartbeam-robust', version 1; conventions of
        :mod:`smartbeam._json`)."""
        return {"format": {"name": "smartbeam-robust", "version": 1},
                **_json.encode({
                    "uncertainty": self.uncertainty.to_dict(), "nominal": self.nominal,
                    "nominal_decay": self.nominal_decay,
                    "decay_lower_estimate": self.decay_lower_estimate,
                    "decay_upper_bound": self.decay_upper_bound,
                    "worst_case": self.worst_case, "worst_case_pole": self.worst_case_pole,
                    "worst_case_mode": self.worst_case_mode, "lipschitz": self.lipschitz,
                    "margin": self.margin, "maneuver": self.maneuver,
                    "spillover": self.spillover, "vertices": self.vertices,
                    "evaluations": self.evaluations, "settings": self.settings,
                    "timing": self.timing})}

    def __str__(self):
        def vals(d):
            return ", ".join(f"{k}={v:.4g}" for k, v in d.items())

        m = self.margin
        lines = [
            f"Robust analysis over {self.uncertainty}",
            f"  nominal decay rate             {self.nominal_decay:8.3f} 1/s",
            f"  worst decay rate over the box  {self.decay_upper_bound:.3f} 1/s (worst case "
            f"found; Lipschitz estimate of a lower bound {self.decay_lower_estimate:.3f})",
            f"  worst case                     {vals(self.worst_case)}",
            f"    slowest pole {self.worst_case_pole.real:+.3f} "
            f"{self.worst_case_pole.imag:+.2f}j 1/s"
            + (f", plant mode {self.worst_case_mode}" if self.worst_case_mode else ""),
            f"  stability margin (box scale)   {m['upper']:.3g} ({m['limited_by']}; "
            f"Lipschitz estimate of a lower bound {m['lower']:.3g})",
        ]
        if m["destabilizing"] is not None:
            lines.append(f"    destabilising values         {vals(m['destabilizing'])} "
                         f"(decay {m['destabilizing_decay']:.3g} 1/s)")
        man = self.maneuver
        if man:
            lines.append(f"  maneuver peaks (nominal / worst case): PZT "
                         f"{man['nominal']['peak_voltage_V']:.1f} / "
                         f"{man['worst_case']['peak_voltage_V']:.1f} V (limit "
                         f"{man['voltage_limit']:.0f} V), torque "
                         f"{man['nominal']['peak_torque_Nm']:.3f} / "
                         f"{man['worst_case']['peak_torque_Nm']:.3f} N m")
            for label in ("nominal", "worst_case"):
                row = man[label]
                reach = row["reaching_assumptions"]
                broken = ", ".join(
                    f"{k} {v['value']:.3g} > {v['limit']:.3g}" for k, v in reach.items()
                    if not v["met"])
                lines.append(
                    f"    {label.replace('_', ' ')}: sigma outside the layer "
                    f"{row['sigma_outside_after_tf_s']:.3g} s after t_f"
                    + (" (still at the end)" if row["sigma_outside_at_end"] else "")
                    + f", tracking error after t_f up to "
                    f"{row['max_tracking_error_after_tf_rad']:.3g} rad; reaching condition "
                    f"{row['reaching']}" + (f" ({broken})" if broken else ""))
        for row in self.spillover:
            lines.append(f"  {row['plant_modes']:>2d} plant modes ({row['sample_rate']:.0f} Hz): "
                         f"decay nominal {row['nominal_decay']:.3f}, worst case "
                         f"{row['worst_case_decay']:.3f}, weakest checked "
                         f"{row['min_decay']:.3f} 1/s")
        lines.append(f"  {self.timing['n_evaluations']} loop evaluations in "
                     f"{self.timing['total_s']:.1f} s")
        return "\n".join(lines)


# ------------------------------------------------------------------- analysis
def _rate_for(plant, sample_rate):
    """The sample rate to use with a plant: ``sample_rate`` or, if the plant's highest
    mode needs more, the next kHz above twice that frequency."""
    needed = 2.0 * float(plant.natural_frequencies()[-1])
    if sample_rate >= needed:
        return float(sample_rate)
    return float(1000.0 * math.ceil(needed * 1.02 / 1000.0))


def _maneuver_peaks(loop, trajectory, t_end):
    """The maneuver's peaks and its nonlinear story at one point: how long sigma stays
    outside the boundary layer after t_f, the tracking error there, and the reaching
    condition's and tracking bound's verdicts (check_certificates)."""
    response = loop.simulate(trajectory, t_end)
    m = response_metrics(response, trajectory.t_f)
    out, t = response.outputs, np.asarray(response.time)
    after = t >= trajectory.t_f
    outside = np.abs(np.asarray(out["sigma"])) >= loop.slow_law.boundary_layer
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    error = np.abs(np.asarray(out["theta"]) - np.asarray(out["theta_d"]))
    report = check_certificates(loop, response, trajectory)
    reach, track = report.check("sliding_reaching"), report.check("tracking_bound")
    assumptions = {a.name: {"value": a.value, "limit": a.limit, "met": a.met}
                   for a in reach.assumptions}
    return {"peak_voltage_V": m["peak_voltage_V"], "peak_torque_Nm": m["peak_torque_Nm"],
            "sigma_outside_after_tf_s": float(np.sum(outside & after) * dt),
            "sigma_outside_at_end": bool(outside[-1]),
            "max_tracking_error_after_tf_rad": float(np.max(error[after])),
            "final_tracking_error_rad": float(error[-1]),
            "reaching": reach.verdict, "reaching_assumptions": assumptions,
            "tracking_bound": track.verdict}


def robust_analysis(design, params=None, uncertainty=None, *, plant_modes=None,
                    sample_rate=None, pzt=True, budget=200, tolerance=0.02,
                    safety=2.0, margin=True, max_scale=4.0, margin_budget=60,
                    instability_tolerance=0.05, spillover_modes=SPILLOVER_MODES,
                    trajectory=None, maneuver=True):
    """Worst decay rate, stability margin and spillover of a design over a parameter box.

    Parameters
    ----------
    design : DesignSet or SampledLoop
        The gains (closed with :func:`smartbeam.build_loop`) or any loop, whose plant
        is rebuilt at each parameter point (``loop.replace(plant=...)``).
    params : ArmParameters, optional
        The nominal arm, to which the box's values are applied (default: the
        design's recorded arm if it is a loop, else :meth:`ArmParameters.paper`).
    uncertainty : mapping or UncertaintyBox, optional
        ``name -> (low, high)`` (:data:`~smartbeam.design.uncertainty.UNCERTAIN_PARAMETERS`);
        default the box of the design's requirements (``design.requirements.uncertainty``)
        or :func:`~smartbeam.design.uncertainty.default_uncertainty`.
    plant_modes : int, optional
        Modes of the validation plant of the search (default: the loop's, 10 for a
        DesignSet).
    sample_rate : float, optional
        Loop rate [Hz] (default: the loop's, 10 kHz for a DesignSet).
    pzt : bool, optional
        With a DesignSet: False analyses the motor-only loop.
    budget : int, optional
        Loop evaluations of the worst-case branch and bound (default 200; it stops
        earlier when the bounds meet).
    tolerance : float, optional
        Stop the branch and bound when the gap between the bounds is below
        ``tolerance * max(1, |worst|)`` [1/s].
    safety : float, optional
        Factor on the estimated Lipschitz constants (default 2).
    margin : bool, optional
        Compute the stability margin (default True).
    max_scale : float, optional
        Largest box scale searched for the margin (default 4).
    margin_budget : int, optional
        Evaluations of the margin's lower-bound branch and bound.
    instability_tolerance : float, optional
        The destabilising values reported make the loop grow at least this fast
        [1/s] (default 0.05), unless the search range ends first.
    spillover_modes : sequence of int, optional
        Plant mode counts of the spillover check (default 10, 20, 30); the sample
        rate is raised where a plant's highest mode needs it (reported).
    trajectory : QuinticTrajectory, optional
        Maneuver of the peak voltage and torque (default the paper's).
    maneuver : bool, optional
        Simulate the maneuver at the nominal point and the worst case (default True).

    Returns
    -------
    RobustReport

    Raises
    ------
    ValueError
        If an argument is invalid (an uncertainty entry is named).

    Examples
    --------
    >>> import smartbeam
    >>> loop = smartbeam.paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> report = robust_analysis(loop, uncertainty={"tip_mass": (0.0, 0.2)}, budget=12,
    ...                          margin=False, spillover_modes=(), maneuver=False)
    >>> lower, worst = report.worst_decay
    >>> bool(lower <= worst <= report.nominal_decay)
    True
    """
    with _small_matrix_threads():
        return _robust_analysis(design, params, uncertainty, plant_modes=plant_modes,
                                sample_rate=sample_rate, pzt=pzt, budget=budget,
                                tolerance=tolerance, safety=safety, margin=margin,
                                max_scale=max_scale, margin_budget=margin_budget,
                                instability_tolerance=instability_tolerance,
                                spillover_modes=spillover_modes, trajectory=trajectory,
                                maneuver=maneuver)


def _small_matrix_threads():
    """One BLAS thread while the analysis runs: its matrices are small (tens of rows), and a
    multi-threaded BLAS spends more on waking and waiting for threads than on them (on a
    busy machine a 24 x 24 matrix exponential took 15 ms with the default threads, 0.3 ms
    with one). A no-op without threadpoolctl."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _robust_analysis(design, params, uncertainty, *, plant_modes, sample_rate, pzt, budget,
                     tolerance, safety, margin, max_scale, margin_budget,
                     instability_tolerance, spillover_modes, trajectory, maneuver):
    t0, c0 = time.perf_counter(), time.process_time()
    if plant_modes is not None:
        plant_modes = integer("plant_modes", plant_modes, low=1, high=MAX_MODES)
    try:
        spillover_modes = tuple(spillover_modes)
    except TypeError:
        raise ValueError(f"spillover_modes must be a sequence of mode counts, got "
                         f"{spillover_modes!r}") from None
    spillover_modes = tuple(integer("spillover_modes", n, low=1, high=MAX_MODES)
                            for n in spillover_modes)
    if isinstance(design, SampledLoop):
        loop = design
        base = loop.plant.params if params is None else params
        recorded = None
        modes = int(plant_modes) if plant_modes is not None else loop.plant.n_modes
        rate = float(sample_rate) if sample_rate is not None else loop.sample_rate
        if modes != loop.plant.n_modes or rate != loop.sample_rate:
            loop = loop.replace(plant=FlexibleArm(base, modes), sample_rate=rate)
    else:
        base = ArmParameters.paper() if params is None else params
        req = getattr(design, "requirements", None)  # the uncertainty the arm really has
        recorded = None if req is None or req.uncertainty is None or not req.uncertainty.dim \
            else req.uncertainty
        modes = 10 if plant_modes is None else int(plant_modes)
        rate = DEFAULT_SAMPLE_RATE if sample_rate is None else float(sample_rate)
        loop = build_loop(design, base, plant_modes=modes, sample_rate=rate, pzt=pzt,
                          certify="off")
    _validate.instance("params", base, ArmParameters, "an ArmParameters")
    if uncertainty is None:
        box = uncertainty_box(recorded, base) if recorded else default_uncertainty(base)
    else:
        box = uncertainty_box(uncertainty, base)
    for name, lo, hi in zip(box.names, box.low, box.high, strict=True):
        for end in sorted({lo, hi}):  # an unusual end of the box warns, once
            apply_plant_values(base, {name: end})
    if not box.free:
        raise ValueError(
            f"the uncertainty box {box.as_mapping()} has no width (every range has low == "
            "high): robust analysis searches a box; give at least one range with low < high "
            "(certify_loop checks a single plant)")
    budget = _validate.integer("budget", budget, low=1)
    margin_budget = _validate.integer("margin_budget", margin_budget, low=1)
    tolerance = _validate.nonnegative("tolerance", tolerance)
    safety = _validate.nonnegative("safety", safety)
    instability_tolerance = _validate.nonnegative("instability_tolerance",
                                                  instability_tolerance)
    max_scale = _validate.real("max_scale", max_scale, low=1, low_open=True)
    trajectory = QuinticTrajectory.paper() if trajectory is None else trajectory

    f = _Evaluator(loop, base, box, modes, rate)
    nominal = {k: v for k, v in plant_values(base).items() if k in box.names}
    n_u = box.normalized(nominal)
    axes = box.free
    d = box.dim
    nominal_decay = f(n_u, record=False)

    # worst decay: vertices, branch and bound, compass search
    vertex_rows = []
    for v in box.vertices():
        u = box.normalized(v)
        value = f(u)
        poles = f.cached_poles(u)
        vertex_rows.append({"values": v, "decay": value, "poles": poles})
    bb = _worst_decay(f, d, axes, budget=budget + f.n_evaluations, safety=safety,
                      tolerance=tolerance)
    best_u, best = min(f.points, key=lambda p: p[1])
    best_u, best = _compass(f, best_u, axes)
    bb.refresh()
    lower = min(float(np.min(bb.lower_bounds())), best)
    worst_values = box.point(best_u)
    worst_loop = f.loop_at(worst_values)
    cert = certify_loop(worst_loop)
    slopes = bb.max_slopes.copy()
    widths = np.array(box.high) - np.array(box.low)
    lipschitz = {name: float(safety * slopes[j] / widths[j]) if widths[j] > 0 else 0.0
                 for j, name in enumerate(box.names)}

    # stability margin
    margin_out = {"lower": math.nan, "upper": math.nan, "destabilizing": None,
                  "destabilizing_decay": math.nan, "limited_by": "not computed",
                  "max_scale": float(max_scale), "ray": {"scale": [], "decay": []}}
    if margin and axes:
        s_cap, limited = float(max_scale), "max_scale"
        for j in axes:  # the largest scale at which the scaled box is a valid arm
            for extent in (1.0 - n_u[j], -n_u[j]):
                e = np.zeros(d)
                e[j] = extent
                if abs(extent) > 1e-12:
                    s_j = _valid_scale(base, box, n_u, e, s_cap)
                    if s_j < s_cap:
                        s_cap, limited = s_j, f"validity of {box.names[j]}"
        weak = sorted(vertex_rows, key=lambda r: r["decay"])[:3]
        starts = [best_u, *(box.normalized(r["values"]) for r in weak)]
        s_upper, found, found_decay, ray = math.inf, None, math.nan, []
        for u in starts:
            direction = u - n_u
            scale = _scale_of(u, n_u, axes)
            if not (math.isfinite(scale) and scale > 1e-12):
                continue
            direction = direction / scale  # on the boundary of the unit box
            crossing, point, decay, samples = _ray_crossing(
                f, n_u, direction, f(n_u + direction), s_cap,
                instability_tolerance=instability_tolerance)
            if crossing is not None and crossing < s_upper:
                s_upper, found, found_decay, ray = crossing, point, decay, samples
        s_top = s_upper if found is not None else s_cap
        dom_lo = n_u - s_top * n_u
        dom_hi = n_u + s_top * (1.0 - n_u)
        for j in range(d):
            if j not in axes:
                dom_lo[j] = dom_hi[j] = n_u[j]
        certified = 1.0 if lower > 0 else 0.0
        s_low, _ = _margin_lower_bound(f, n_u, dom_lo, dom_hi, axes, s_top,
                                       budget=margin_budget, safety=safety,
                                       certified_scale=certified)
        margin_out.update(
            lower=float(s_low), upper=float(s_upper) if found is not None else math.inf,
            destabilizing=None if found is None else box.point(found),
            destabilizing_decay=float(found_decay),
            limited_by="instability" if found is not None else limited,
            reached_scale=float(s_top),
            ray={"scale": [s for s, _ in ray], "decay": [v for _, v in ray]})

    # maneuver peaks
    maneuver_out = {}
    if maneuver:
        t_end = trajectory.t_f + 3.0
        maneuver_out = {
            "nominal": _maneuver_peaks(loop, trajectory, t_end),
            "worst_case": _maneuver_peaks(worst_loop, trajectory, t_end),
            "voltage_limit": float(loop.voltage_limit),
            "torque_limit": float(loop.torque_limit),
            "t_end": t_end,
        }

    # spillover
    weakest = sorted(vertex_rows, key=lambda r: r["decay"])[:2]
    checks = [("nominal", nominal, n_u), ("worst_case", worst_values, best_u)] + [
        (f"vertex{i}", r["values"], box.normalized(r["values"]))
        for i, r in enumerate(weakest)]
    spill = []
    for n_modes in spillover_modes:
        n_modes = int(n_modes)
        if n_modes == modes and f.loop.plant.params == base:  # the search's own plants
            nominal_arm, plants = f.loop.plant, None
        else:  # the nominal arm and the points', built together
            with warnings.catch_warnings():  # robust_analysis warned about the box's ends
                warnings.simplefilter("ignore", ParameterWarning)
                nominal_arm, *plants = FlexibleArm.many(
                    [base, *(apply_plant_values(base, values) for _, values, _ in checks)],
                    n_modes)
        rate_n = _rate_for(nominal_arm, rate)
        row = {"plant_modes": n_modes, "sample_rate": rate_n}
        decays = {}
        for k, (label, values, u) in enumerate(checks):
            if n_modes == modes and rate_n == rate and f.cached_value(u) is not None:
                decays[label] = f.cached_value(u)  # evaluated by the search: the same loop
                continue
            if plants is None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", ParameterWarning)
                    plant = FlexibleArm(apply_plant_values(base, values), n_modes)
            else:
                plant = plants[k]
            r = _rate_for(plant, rate_n)
            changes = {"plant": plant} if r == loop.sample_rate else \
                {"plant": plant, "sample_rate": r}
            decays[label] = float(-np.max(loop.replace(**changes).linearized_poles().real))
        key = min(decays, key=decays.get)
        row.update(nominal_decay=decays["nominal"], worst_case_decay=decays["worst_case"],
                   min_decay=decays[key],
                   min_values={label: values for label, values, _ in checks}[key])
        spill.append(row)

    points = np.array([u for u, _ in f.points])
    evaluations = {"points": {name: [box.point(u)[name] for u in points]
                              for name in box.names},
                   "decay": [v for _, v in f.points]}
    return RobustReport(
        uncertainty=box, nominal=nominal, nominal_decay=nominal_decay,
        decay_lower_estimate=float(lower), decay_upper_bound=float(best),
        worst_case=worst_values, worst_case_pole=complex(cert.slowest_pole),
        worst_case_mode=cert.mode, lipschitz=lipschitz, margin=margin_out,
        maneuver=maneuver_out, spillover=spill, vertices=vertex_rows,
        evaluations=evaluations,
        settings={"plant_modes": modes, "sample_rate": rate, "budget": int(budget),
                  "tolerance": float(tolerance), "safety": float(safety),
                  "max_scale": float(max_scale), "margin_budget": int(margin_budget),
                  "instability_tolerance": float(instability_tolerance),
                  "spillover_modes": [int(n) for n in spillover_modes],
                  "loop": loop.kind, "pzt": bool(loop.pzt_on),
                  "parameters": {n: UNCERTAIN_PARAMETERS[n] for n in box.names}},
        timing={"total_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                "n_evaluations": f.n_evaluations},
    )
