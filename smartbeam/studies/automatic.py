"""Automatic design: search the design choices and return the best certified design.

:func:`auto_design` takes an arm and its :class:`~smartbeam.DesignRequirements` and
searches the choices a designer makes by hand: the design model's mode count, the slow
bandwidth, the fast loop's pole region (decay rate and damping), the observer rates, and
whether the fast observer and the sliding surface are designed for the whole uncertainty
box (with one common Lyapunov matrix or one per vertex). Each candidate is certified

(a) linearised: the sampled loop on a validation plant with more modes, at the
    requirements' sample rate, at every vertex of the uncertainty box, at sampled interior
    points and at the nominal arm (:func:`~smartbeam.certify_loop`: every pole decays at
    :data:`~smartbeam.loop.certify.MIN_DECAY_RATE` or faster); and
(b) by nonlinear simulation of the maneuver, with the requirements' sensors, at the box's
    worst points (the slowest linearised points and the lightest and heaviest arms): the
    hub within ``final_error`` of the target from ``t_f + settling_time`` on, the motor
    torque never at its limit after ``t_f`` and the PZT voltage (which the amplifier clips
    during the maneuver) off its limit for good within :data:`SATURATION_TIME` settling
    times after ``t_f`` (a certified design whose PZT is clipped after ``t_f`` says so in
    its table row and its summary), the sliding
    variable back inside its boundary layer by ``t_f + settling_time``, and the tip's
    residual vibration decaying.

The sliding surface's peak-torque bound (:func:`~smartbeam.design_sliding_surface`)
is recorded for each candidate but does not refuse one: it takes the reference
acceleration, the boundary layer's worst error rate and the switching term at their peaks
at once, several times the torque the runs need. The law clips the torque at the limit,
and the nonlinear runs at the box's heaviest and lightest arms decide (a certified
design whose bound exceeds the limit says so in its table row and its summary).

The slow observer's rate is searched too (:data:`SLOW_OBSERVER_FACTORS` times the
requirements' rule): an observer fast enough for its rate estimate to follow the hub's
motion in the first flexible mode lets the hub torque, collocated with the encoder, damp
that mode where the patch has little authority. Such an observer is outside the slow time
scale (the design records its ratio to the first flexible frequency,
``DesignMetadata.slow_observer_time_scale_ratio``); the certification on the validation
plant over the box is what proves the loop.

*Best* means: certified, then the largest worst-case linearised decay rate over the box,
then the lowest peak PZT voltage of the nonlinear runs. Performance targets the arm
cannot reach (a fast-loop decay the patch cannot give within its voltage) are relaxed,
down to the most the patch gives within ``v_max``, and the relaxation is reported.
When no candidate whose fast loop stays within ``v_max`` for the whole maneuver is
certified, saturating candidates are tried (:data:`SATURATION_FACTORS`): the fast loop
designed for a multiple of ``v_max`` and clipped at ``v_max`` during the maneuver,
certified by (a) and by (b) with the PZT off its limit within :data:`SATURATION_TIME`
settling times after ``t_f``; the design records it (``metadata.extra['pzt_saturation']``).
When no candidate certifies,
:class:`~smartbeam.exceptions.NoCertifiedDesignError` names the physical limit with
numbers and the smallest change that works (each confirmed by running the search again).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time

import numpy as np

from ..design import (
    PAYLOAD_SCHEDULE,
    DesignRequirements,
    FastFeedbackProblem,
    design_all,
    design_scheduled,
    sizing_trajectory,
)
from ..design.robust_models import rigid_inertia_range
from ..design.uncertainty import apply_plant_values, uncertainty_box
from ..exceptions import (
    DesignInfeasibleError,
    InputTypeError,
    NoCertifiedDesignError,
    SmartbeamError,
    SplitError,
)
from ..loop import Disturbances, build_loop, certify_loop
from ..loop.certify import MIN_DECAY_RATE
from ..loop.metrics import sigma_out_of_layer_time
from ..model import ArmParameters, FlexibleArm, split
from .scheduled import certify_scheduled

__all__ = ["AutoDesignResult", "auto_design", "nonlinear_check"]

#: Interior points of the box sampled by the linearised certification.
INTERIOR_POINTS = 6
#: How far the search relaxes an unreachable fast-loop decay rate (factor per step).
RELAX_FACTOR = 0.6
#: Designs tried at the relaxed targets ``RELAX_FACTOR ** k`` (k = 0, 1, ...) before the
#: search looks for the patch's own limit.
RELAX_STEPS = 5
#: Bisection steps between the last relaxed target the patch cannot give and the design
#: model's structural damping (no voltage needed): the fast loop then asks for the most
#: the patch gives within ``v_max``, to within a few per cent.
AUTHORITY_STEPS = 3
#: Voltage factors of the saturating candidates, tried when no candidate within the
#: voltage limit is certified: the fast loop is designed for ``factor * v_max`` (so
#: its linear voltage certificate holds for torque jumps up to ``1 / factor`` of the
#: maneuver's peak torque), the amplifier clips it at ``v_max`` while the maneuver
#: drives it harder, and the candidate is accepted only if the nonlinear runs at the
#: box's worst points pass with the PZT off its limit within SATURATION_TIME of t_f.
SATURATION_FACTORS = (3.0, 9.0)
#: The time after ``t_f`` [in units of the requirements' ``settling_time``] by which
#: a candidate's PZT must be off its voltage limit for good (the same for every
#: candidate; a saturating one is clipped for longer during the maneuver).
SATURATION_TIME = 0.5
#: Largest design-model mode count whose fast observer the search designs with one
#: Lyapunov matrix per vertex of the box (beyond it the LMI costs minutes).
MAX_VERTEX_MODES = 2


@dataclasses.dataclass(frozen=True)
class AutoDesignResult:
    """The outcome of :func:`auto_design`.

    Attributes
    ----------
    design : DesignSet
        The best certified design (its requirements are the ones it was made with).
    requirements : DesignRequirements
        The requirements asked for, resolved for the arm.
    worst_decay : float
        Worst linearised decay rate over the box [1/s] (vertices, interior, nominal).
    worst_point : dict
        Where it is.
    nonlinear : list of dict
        The nonlinear runs at the worst points (:func:`nonlinear_check`).
    binding : str
        The constraint nearest its limit in the certified design.
    relaxed : dict
        ``name -> (asked, certified)`` for the targets the search relaxed.
    table : list of dict
        Every candidate tried: its choices, the worst decay, the nonlinear verdict and
        what failed.
    search_time : float
        CPU time of the search [s].

    Examples
    --------
    >>> import smartbeam
    >>> req = smartbeam.DesignRequirements(sample_rate=2000.0,
    ...                                    uncertainty={"hub_inertia": (0.09, 0.11)})
    >>> res = smartbeam.auto_design(smartbeam.ArmParameters.paper(), req, plant_modes=5,
    ...                             max_modes=2, interior_points=0)  # doctest: +SKIP
    >>> res.worst_decay >= 0.1, res.design.requirements.sample_rate  # doctest: +SKIP
    (True, 2000.0)
    """

    design: object
    requirements: DesignRequirements
    worst_decay: float
    worst_point: dict
    nonlinear: list
    binding: str
    relaxed: dict
    table: list
    search_time: float

    def table_text(self):
        """The search table as fixed-width text."""
        return format_table(self.table)

    def __str__(self):
        d = self.design
        lines = [f"certified: {d.metadata.n_modes}-mode design model, worst decay "
                 f"{self.worst_decay:.3g} 1/s over the box (at {_point_text(self.worst_point)}); "
                 f"binding: {self.binding}"]
        for name, (asked, got) in self.relaxed.items():
            lines.append(f"relaxed {name}: asked {asked:.4g}, certified {got:.4g}")
        saturation = d.metadata.extra.get("pzt_saturation")
        if saturation:
            lines.append(saturation["text"])
        lines += [f"note: {r['note']}" for r in self.table
                  if r["result"] == "certified" and r.get("note")]
        lines.append(f"search: {len(self.table)} candidates in {self.search_time:.1f} s")
        return "\n".join(lines)


def _point_text(point):
    return ", ".join(f"{k}={v:.4g}" for k, v in sorted(point.items())) or "nominal"


def format_table(rows):
    """Fixed-width text of a search table (one line per candidate)."""
    head = (f"{'modes':>5} {'bw':>6} {'decay':>6} {'zeta':>5} {'f.obs':>6} {'s.obs':>6} "
            f"{'robust':>7} {'worst':>8}  result")
    out = [head]
    for r in rows:
        worst = r.get("worst_decay")
        worst = "-" if worst is None or not math.isfinite(worst) else f"{worst:.3g}"
        slow = r.get("slow_observer_decay_rate")
        slow = "-" if slow is None else f"{slow:.3g}"
        out.append(f"{r['n_modes']:>5} {r['bandwidth']:>6.3g} {r['decay_rate']:>6.3g} "
                   f"{r['min_damping']:>5.3g} {r['fast_observer_decay_rate']:>6.3g} "
                   f"{slow:>6} {r['robust']:>7} {worst:>8}  {_saturation_tag(r)}{r['result']}"
                   + (f" ({r['note']})" if r.get("note") else ""))
    return "\n".join(out)


def _saturation_tag(row):
    factor = row.get("voltage_factor", 1.0)
    return "" if factor == 1.0 else f"[fast loop for {factor:g} x v_max, clipped] "


# --------------------------------------------------------------------- certification
def _box_points(box, params, interior, seed=0):
    """Vertices, interior samples and the nominal arm: (label, values) pairs."""
    points = [("nominal", {})]
    if box is None or not box.dim:
        return points
    points += [("vertex", v) for v in box.vertices()]
    points += [("interior", v) for v in box.sample(interior, seed=seed)]
    return points


def _plants(points, params, plant_modes):
    return [FlexibleArm(apply_plant_values(params, values), plant_modes)
            for _, values in points]


def _linear_certificates(design, params, req, points, plants):
    """The certificate of the loop at every point (nominal arm's design, point's plant)."""
    base = build_loop(design, params, plant_modes=plants[0].n_modes,
                      sample_rate=req.sample_rate, certify="off")
    certs = []
    for plant in plants:
        loop = base.replace(plant=plant)
        certs.append(certify_loop(loop))
    return base, certs


def nonlinear_check(loop, requirements, *, seed=0, saturation_time=0.0):
    """Run the maneuver on ``loop`` with the requirements' sensors and check it.

    Parameters
    ----------
    loop : SampledLoop
        A loop (its plant at the point to check).
    requirements : DesignRequirements
        Resolved requirements (maneuver, limits, sensors, ``final_error``,
        ``settling_time``).
    seed : int, optional
        Seed of the sensor noise.
    saturation_time : float, optional
        Time [s] after ``t_f`` during which the PZT may still be at its voltage limit
        (a fast loop that the amplifier clips during the maneuver; default 0: never
        after ``t_f``). The motor torque may never be at its limit after ``t_f``.

    Returns
    -------
    dict
        ``passed`` (bool), ``failed`` (the criteria that failed), and the numbers:
        ``final_error`` [rad] (largest hub error from ``t_f + settling_time`` on),
        ``peak_voltage`` [V], ``peak_torque`` [N m], ``pinned`` (fraction of samples after
        ``t_f`` at a limit), ``voltage_saturated_time`` [s] (last time the PZT is at its
        voltage limit, minus ``t_f``; 0 if not after ``t_f``), ``sigma_out_time`` [s]
        (:func:`~smartbeam.loop.sigma_out_of_layer_time`: last time after ``t_f`` that
        sigma is outside its boundary layer, minus ``t_f``), ``tip_ratio`` (late over
        early residual tip amplitude after ``t_f``).

    Examples
    --------
    >>> import smartbeam
    >>> loop = smartbeam.paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> req = smartbeam.DesignRequirements.paper().resolve(smartbeam.ArmParameters.paper())
    >>> nonlinear_check(loop, req)["passed"]  # doctest: +SKIP
    True
    """
    req = requirements
    traj = req.maneuver
    t_settle = traj.t_f + req.settling_time
    t_end = t_settle + max(1.0, 0.5 * req.settling_time)
    dist = Disturbances(sensor_noise=req.sensor_noise,
                        encoder_resolution=req.encoder_resolution, seed=seed)
    try:
        resp = loop.simulate(traj, t_end, disturbances=dist)
    except SmartbeamError as err:
        return {"passed": False, "failed": [f"diverged ({str(err).split(';')[0]})"]}
    out = resp.outputs
    t = np.asarray(resp.time)
    theta = np.asarray(out["theta"])
    after = t >= traj.t_f
    late = t >= t_settle
    final_error = float(np.max(np.abs(theta[late] - traj.theta_f)))
    v = np.abs(np.asarray(out["v_pa"]))
    tau = np.abs(np.asarray(out["tau"]))
    v_lim, tau_lim = req.voltage_limit, req.torque_limit
    at_v, at_tau = v >= 0.999 * v_lim, tau >= 0.999 * tau_lim
    pinned = float(np.mean(at_v[after] | at_tau[after]))
    saturated = t[after & at_v]
    saturated = float(saturated[-1] - traj.t_f) if saturated.size else 0.0
    sigma_out = sigma_out_of_layer_time(t, out["sigma"], traj.t_f,
                                        float(loop.controller.slow.boundary_layer))
    tip = np.abs(np.asarray(out["tip"]))
    span = t_end - traj.t_f
    early = after & (t < traj.t_f + 0.3 * span)
    tail = t >= t_end - 0.3 * span
    tip_ratio = float(np.max(tip[tail]) / max(np.max(tip[early]), 1e-12))
    failed = []
    if final_error > req.final_error:
        failed.append(f"final error {math.degrees(final_error):.3g} deg > "
                      f"{math.degrees(req.final_error):.3g} deg")
    if saturation_time > 0:
        torque_pinned = float(np.mean(at_tau[after]))
        if torque_pinned > 0:
            failed.append(f"motor torque at its limit {100 * torque_pinned:.2g} % of the "
                          f"time after t_f")
        if saturated > saturation_time:
            failed.append(f"PZT at its voltage limit {saturated:.3g} s after t_f > "
                          f"{saturation_time:.3g} s")
    elif pinned > 0:
        failed.append(f"at a limit {100 * pinned:.2g} % of the time after t_f")
    if sigma_out > req.settling_time:
        failed.append(f"sigma outside its layer {sigma_out:.3g} s after t_f > "
                      f"{req.settling_time:.3g} s")
    if tip_ratio > 0.5 and np.max(tip[tail]) > 1e-5:
        failed.append(f"tip residual not decaying (late/early {tip_ratio:.2g})")
    return {"passed": not failed, "failed": failed, "final_error": final_error,
            "peak_voltage": float(np.max(v)), "peak_torque": float(np.max(tau)),
            "pinned": pinned, "voltage_saturated_time": saturated,
            "sigma_out_time": sigma_out, "tip_ratio": tip_ratio}


# ------------------------------------------------------------------------- search
@dataclasses.dataclass(frozen=True)
class _Choice:
    n_modes: int
    bandwidth: float
    decay_rate: float
    min_damping: float
    fast_observer_decay_rate: float
    robust: str = "nominal"  # 'nominal', 'common' or 'vertex'
    #: > 1: the fast loop is designed for this many times the voltage limit (its
    #: certificate holds for an initial set this many times smaller) and the amplifier
    #: clips it at the limit during the maneuver (see SATURATION_FACTORS)
    voltage_factor: float = 1.0
    #: the slow observer's decay rate over the requirements' rule for the bandwidth
    #: (``2 bandwidth M_hi / M_tt``; see SLOW_OBSERVER_FACTORS)
    slow_observer_factor: float = 1.0


#: Faster slow observers the search tries (times the rule's rate): an observer whose
#: rate estimate follows the hub's motion in the first flexible mode lets the hub torque
#: damp that mode, where a patch with little authority cannot.
SLOW_OBSERVER_FACTORS = (2.0, 4.0, 8.0)


def _with_torque_limit(design, torque_limit):
    """A design made with no torque limit, with ``torque_limit`` restored (its law clips
    at it; its requirements record it).

    The sliding surface's peak-torque bound (:func:`~smartbeam.design_sliding_surface`:
    ``M0 (A + lambda E) + k`` with the layer's worst error rate ``E = 2 alpha``) assumes the
    reference acceleration, the error rate and the switching term all at their peaks at
    once; on the random lab arms it is several times the torque the nonlinear runs at the
    box's worst points need. The search therefore records the bound and leaves the torque
    to the nonlinear check (the law clips at the limit; a run pinned at it after ``t_f``,
    or one that misses the final error or the boundary-layer time, fails).
    """
    req = dataclasses.replace(design.requirements, torque_limit=torque_limit)
    smc = dataclasses.replace(design.sliding_mode, torque_limit=torque_limit)
    return dataclasses.replace(design, sliding_mode=smc, metadata=dataclasses.replace(
        design.metadata, requirements=req))


def _key(choice):
    """A choice to 9 significant digits (a relaxation reached by two paths is one)."""
    return tuple(float(f"{v:.9g}") if isinstance(v, float) else v
                 for v in dataclasses.astuple(choice))


class _RememberedDesigns:
    """A :class:`~smartbeam.design.FastFeedbackProblem` that designs each specification
    once: the search's candidates differ in the slow loop and the observers far more
    often than in the fast loop (and a relaxation reached again asks again)."""

    def __init__(self, problem):
        self.problem, self.outcomes = problem, {}

    def design(self, **spec):
        key = tuple(sorted(spec.items()))
        if key not in self.outcomes:
            try:
                self.outcomes[key] = (self.problem.design(**spec), None)
            except DesignInfeasibleError as err:
                self.outcomes[key] = (None, err)
        design, err = self.outcomes[key]
        if err is not None:
            raise err
        return design


class _Search:
    """One search: the requirements, the box's points and plants, the problems per mode
    count, and the table."""

    def __init__(self, params, req, plant_modes, max_modes, interior, budget):
        self.params, self.req = params, req
        self.plant_modes, self.max_modes = plant_modes, max_modes
        self.budget, self.start = budget, time.process_time()
        self.points = _box_points(req.uncertainty, params, interior)
        self.plants = _plants(self.points, params, plant_modes)
        self.inertias = [plant.rigid_inertia for plant in self.plants]
        self.models, self.problems = {}, {}
        self.table, self.results = [], {}
        self.designed = {}  # the rows by the choice a design used (after relaxing)

    def elapsed(self):
        """CPU time of the search so far [s] (wall time depends on the machine's load)."""
        return time.process_time() - self.start

    def model(self, n):
        if n not in self.models:
            self.models[n] = split(FlexibleArm(self.params, n))
            self.problems[n] = _RememberedDesigns(FastFeedbackProblem(
                self.models[n], trajectory=sizing_trajectory(self.req.maneuver,
                                                             self.models[n])))
        return self.models[n]

    def design(self, choice):
        """The design of a choice, relaxing an unreachable decay rate; (design, choice)."""
        model = self.model(choice.n_modes)
        v_max = self.req.voltage_limit
        base = dataclasses.replace(self.req, bandwidth=choice.bandwidth,
                                   voltage_limit=v_max * choice.voltage_factor,
                                   decay_rate=choice.decay_rate,
                                   min_damping=choice.min_damping,
                                   fast_observer_decay_rate=choice.fast_observer_decay_rate,
                                   slow_observer_decay_rate=None, resolved=False)
        kw = {}
        if choice.robust == "nominal":
            kw["uncertainty"] = {}
        else:  # the fast observer and the sliding surface for the whole box
            kw["uncertainty"] = self.req.uncertainty
            kw["lyapunov"] = choice.robust
        problem = self.problems[choice.n_modes]
        first = choice

        def scaled(c, scale):
            return dataclasses.replace(
                c, decay_rate=c.decay_rate * scale, min_damping=c.min_damping * scale,
                fast_observer_decay_rate=c.fast_observer_decay_rate * scale)

        def attempt(c):
            req = dataclasses.replace(base, decay_rate=c.decay_rate, min_damping=c.min_damping,
                                      fast_observer_decay_rate=c.fast_observer_decay_rate
                                      ).resolve(model)
            # the slow observer at its factor of the rule; the torque bound recorded, not
            # a refusal (_with_torque_limit)
            req = dataclasses.replace(req, slow_observer_decay_rate=req.
                                      slow_observer_decay_rate * c.slow_observer_factor,
                                      torque_limit=math.inf)
            try:
                design = design_all(model, req, fast_problem=problem, **kw)
            except DesignInfeasibleError as err:
                if err.requirement not in ("v_max", "decay_rate", "min_damping") and \
                        err.status not in ("v_max",):
                    raise
                return None
            design = _with_torque_limit(design, self.req.torque_limit)
            if c.voltage_factor != 1.0:
                design = _saturating(design, v_max, c.voltage_factor)
            return design, c

        for _ in range(RELAX_STEPS):
            out = attempt(choice)
            if out is not None:
                return out
            choice = scaled(choice, RELAX_FACTOR)
        # the patch cannot give even that: the largest fast-loop target within v_max,
        # by bisection (geometric) down to the design model's own structural damping,
        # where no PZT voltage is needed at all
        failed = RELAX_FACTOR ** (RELAX_STEPS - 1)
        floor = _open_loop_scale(model, first)
        if not 0.0 < floor < failed:
            floor = failed * RELAX_FACTOR**3
        best = attempt(scaled(first, floor))
        if best is None:
            raise DesignInfeasibleError(
                f"no fast loop within v_max = {base.voltage_limit:.4g} V down to a decay "
                f"of {first.decay_rate * floor:.3g} 1/s and a damping of "
                f"{first.min_damping * floor:.3g}", requirement="v_max", status="v_max")
        ok = floor
        for _ in range(AUTHORITY_STEPS):
            mid = math.sqrt(ok * failed)
            out = attempt(scaled(first, mid))
            if out is None:
                failed = mid
            else:
                ok, best = mid, out
        return best

    def evaluate(self, choice):
        """Design and certify (linearised) one choice; the table row."""
        if choice in self.results:
            return self.results[choice]
        row = {"n_modes": choice.n_modes, "bandwidth": choice.bandwidth,
               "decay_rate": choice.decay_rate, "min_damping": choice.min_damping,
               "fast_observer_decay_rate": choice.fast_observer_decay_rate,
               "robust": choice.robust, "voltage_factor": choice.voltage_factor,
               "slow_observer_factor": choice.slow_observer_factor,
               "slow_observer_decay_rate": None,
               "worst_decay": None, "result": "", "design": None}
        try:
            design, used = self.design(choice)
            row.update(decay_rate=used.decay_rate, min_damping=used.min_damping,
                       fast_observer_decay_rate=used.fast_observer_decay_rate,
                       slow_observer_decay_rate=design.requirements.slow_observer_decay_rate)
            if _key(used) in self.designed:  # relaxed onto a candidate already tried
                self.results[choice] = self.designed[_key(used)]
                return self.results[choice]
            self.designed[_key(used)] = row
            loop, certs = _linear_certificates(design, self.params, design.requirements,
                                               self.points, self.plants)
            decays = np.array([c.decay_rate for c in certs])
            worst = int(np.argmin(decays))
            row.update(worst_decay=float(decays[worst]), design=design, loop=loop,
                       decays=decays, worst_index=worst,
                       peak_torque_bound=float(design.sliding_mode.peak_torque_bound))
            cert = certs[worst]
            if decays[worst] < MIN_DECAY_RATE:
                mode = "" if cert.mode is None else f" near plant mode {cert.mode}"
                row["result"] = (f"linear: decay {decays[worst]:.3g} 1/s{mode} at "
                                 f"{_point_text(self.points[worst][1])}")
                row["limit"] = ("spillover" if cert.mode is not None and
                                cert.mode > choice.n_modes else "linear")
                row["mode"] = cert.mode
            else:
                row["result"] = "linear ok"
        except (DesignInfeasibleError, SplitError, ValueError) as err:
            row["result"] = f"design: {str(err).split(';')[0][:90]}"
            row["limit"] = getattr(err, "requirement", None) or "design"
            row["error"] = err
        self.table.append(row)
        self.results[choice] = row
        return row

    def nonlinear(self, row):
        """Nonlinear runs at the worst points of a linearly certified row."""
        decays, loop = row["decays"], row["loop"]
        order = [int(i) for i in np.argsort(decays)[:2]]
        box = self.req.uncertainty
        if box is not None and box.dim:
            order += [int(np.argmin(self.inertias)), int(np.argmax(self.inertias))]
        # every candidate's amplifier clips (the linear certificate covers the loop once
        # it is off its limit): the same allowance after t_f for all of them
        allowed = SATURATION_TIME * row["design"].requirements.settling_time
        seen, runs = set(), []
        for i in order:
            if i in seen:
                continue
            seen.add(i)
            run = nonlinear_check(loop.replace(plant=self.plants[i]), row["design"].requirements,
                                  saturation_time=allowed)
            run["point"] = self.points[i][1]
            runs.append(run)
            if not run["passed"]:
                break
        row["nonlinear"] = runs
        failed = [r for r in runs if not r["passed"]]
        bound = row.get("peak_torque_bound", 0.0)
        if not failed and bound > self.req.torque_limit:
            row["note"] = (f"torque bound {bound:.3g} N m above the "
                           f"{self.req.torque_limit:.3g} N m limit; peak "
                           f"{max(r['peak_torque'] for r in runs):.3g} N m in the runs")
        clipped = max((r.get("voltage_saturated_time", 0.0) for r in runs), default=0.0)
        if not failed and clipped > 0:
            text = (f"PZT clipped at its limit until {clipped:.3g} s after t_f (allowed "
                    f"{allowed:.3g} s)")
            row["note"] = f"{row['note']}; {text}" if row.get("note") else text
        row["result"] = "certified" if not failed else (
            f"nonlinear: {'; '.join(failed[0]['failed'])} at {_point_text(failed[0]['point'])}")
        if failed:
            row["limit"] = "nonlinear"
        elif row["voltage_factor"] != 1.0:  # what the runs showed, in the design's record
            row["design"] = _saturation_record(row["design"], runs)
        return not failed


def _saturating(design, v_max, factor):
    """A design whose fast loop was made for ``factor * v_max``, as the amplifier runs it:
    clipped at ``v_max``. Its fast design says so (``achieved['voltage_certificate']``
    'saturating'; ``requirements['v_max']`` the limit, ``['designed_v_max']`` the
    voltage it was designed for) and so do its requirements (the voltage limit)."""
    fast = design.fast_feedback
    achieved = dict(fast.achieved, voltage_certificate="saturating")
    fast = dataclasses.replace(
        fast, voltage_limit=v_max, achieved=achieved,
        requirements=dict(fast.requirements, v_max=v_max, designed_v_max=factor * v_max))
    meta = design.metadata
    meta = dataclasses.replace(
        meta, requirements=dataclasses.replace(meta.requirements, voltage_limit=v_max))
    return dataclasses.replace(design, fast_feedback=fast, metadata=meta)


def _saturation_record(design, runs):
    """The design with ``metadata.extra['pzt_saturation']``: what is certified of a
    saturating fast loop (see :data:`SATURATION_FACTORS`)."""
    fast = design.fast_feedback
    v_max = fast.voltage_limit
    factor = fast.requirements["designed_v_max"] / v_max
    command = fast.achieved.get("maneuver_peak_voltage")
    command = math.nan if command is None else float(command)
    after = max(r["voltage_saturated_time"] for r in runs)
    record = {
        "voltage_limit": v_max, "designed_v_max": factor * v_max,
        "peak_command": command, "certified_torque_fraction": 1.0 / factor,
        "saturated_after_t_f": after,
        "text": (f"the PZT saturates during the maneuver: the fast loop is designed for "
                 f"{factor * v_max:.4g} V and clipped at {v_max:.4g} V (its linear command "
                 f"over the design maneuver peaks at {command:.4g} V); its linear voltage "
                 f"certificate holds for torque jumps up to 1/{factor:g} of the maneuver's "
                 f"peak torque; the nonlinear runs at the box's worst points pass, the PZT "
                 f"off its limit {after:.3g} s after t_f at most")}
    meta = dataclasses.replace(design.metadata,
                               extra={**design.metadata.extra, "pzt_saturation": record})
    return dataclasses.replace(design, metadata=meta)


def _open_loop_scale(model, choice):
    """The largest factor on a choice's fast-loop decay rate and damping that the design
    model's open fast loop (its structural damping, no PZT) already meets (0 if none)."""
    poles = np.linalg.eigvals(np.asarray(model.fast.A, dtype=float))
    decay = float(np.min(-poles.real))
    damping = float(np.min(-poles.real / np.maximum(np.abs(poles), 1e-300)))
    if not (decay > 0 and damping > 0):
        return 0.0
    return 0.98 * min(decay / choice.decay_rate, damping / choice.min_damping)


def _choice_of(row, **changes):
    """The choice of a table row, with ``changes``."""
    return dataclasses.replace(
        _Choice(row["n_modes"], row["bandwidth"], row["decay_rate"], row["min_damping"],
                row["fast_observer_decay_rate"], row["robust"],
                row.get("voltage_factor", 1.0), row.get("slow_observer_factor", 1.0)),
        **changes)


def _choices_first(req, max_modes):
    return [_Choice(n, req.bandwidth, req.decay_rate, req.min_damping,
                    req.fast_observer_decay_rate) for n in range(1, max_modes + 1)]


def _rigid_torque_needed(params, req):
    """The rigid-body torque of the maneuver at the box's heaviest arm plus the disturbance
    bound [N m]: a floor under any design's peak torque."""
    box = req.uncertainty
    m_hi = rigid_inertia_range(params, box)[1] if box is not None and box.dim else \
        FlexibleArm(params, 1).rigid_inertia
    return m_hi * req.maneuver.peak_acceleration + req.disturbance_bound


def _run_search(params, req, plant_modes, max_modes, interior, budget, skip=False):
    s = _Search(params, req, plant_modes, max_modes, interior, budget)
    if skip:  # a physical limit no design choice moves
        return s, None
    for c in _choices_first(req, max_modes):
        s.evaluate(c)

    def ranked():
        return sorted((r for r in s.table if r["worst_decay"] is not None),
                      key=lambda r: -r["worst_decay"])

    def certified_linearly():
        return any(r["worst_decay"] >= MIN_DECAY_RATE for r in ranked())

    box = req.uncertainty
    robust = box is not None and box.dim
    # 1. nothing designable (the slow loop's torque bound above the limit): a lower
    #    bandwidth asks less of the motor (the error-rate term lambda E of the bound)
    if not ranked():
        for factor in (RELAX_FACTOR, RELAX_FACTOR**2):
            if ranked() or s.elapsed() > budget:
                break
            for n in [r["n_modes"] for r in s.table if r.get("limit") == "torque_limit"][:2]:
                s.evaluate(_Choice(n, req.bandwidth * factor, req.decay_rate,
                                   req.min_damping, req.fast_observer_decay_rate))
    # 2. nothing certified: a slower fast loop and observers spill less into the modes
    #    the design model leaves out (the targets are relaxed, and reported); nominal
    #    candidates first, they cost a second each
    factor = 1.0
    while ranked() and not certified_linearly() and factor > 0.1 and s.elapsed() < budget:
        factor *= RELAX_FACTOR
        lead = ranked()[0]
        for n in sorted({lead["n_modes"], max(1, lead["n_modes"] - 1)}):
            s.evaluate(_Choice(n, lead["bandwidth"], req.decay_rate * factor,
                               req.min_damping * factor, req.fast_observer_decay_rate * factor))
    # 2a. still nothing: a faster slow observer, whose rate estimate follows the hub's
    #     motion in the first flexible mode, so that the hub torque damps that mode (a
    #     patch with little authority leaves it lightly damped)
    if ranked() and not certified_linearly():
        lead = ranked()[0]
        for f in SLOW_OBSERVER_FACTORS:
            if s.elapsed() > budget:
                break
            s.evaluate(_choice_of(lead, slow_observer_factor=f))
    # 2b. still nothing: a lower bandwidth separates the slow loop further from the
    #     flexible modes
    factor = 1.0
    while ranked() and not certified_linearly() and factor > 0.2 and s.elapsed() < budget:
        factor *= RELAX_FACTOR
        lead = ranked()[0]
        s.evaluate(_choice_of(lead, bandwidth=lead["bandwidth"] * RELAX_FACTOR))
    # 3. still nothing: the fast observer and sliding surface for the whole box (the
    #    light and heavy arms' slow loops), with one common Lyapunov matrix, or one per
    #    vertex for the small fast models (its LMI grows with the vertices times the
    #    fast states squared: for 4 modes over a 5-parameter box a minute of CPU)
    if robust and not certified_linearly():
        for lead in ranked()[:2]:
            for kind in ("common", "vertex"):
                if s.elapsed() > budget or certified_linearly():
                    break
                if kind == "vertex" and lead["n_modes"] > MAX_VERTEX_MODES:
                    continue
                s.evaluate(_choice_of(lead, robust=kind))
    # 3. refine the best: bandwidth, observer rate, a faster fast loop, the box-wide parts
    best = ranked()[0] if ranked() else None
    if best is not None:
        base = _choice_of(best)
        variants = [dataclasses.replace(base, bandwidth=base.bandwidth * f) for f in (0.6, 1.4)]
        variants += [dataclasses.replace(base, fast_observer_decay_rate=base.
                                         fast_observer_decay_rate * f) for f in (0.5, 2.0)]
        variants += [dataclasses.replace(base, decay_rate=base.decay_rate * 1.5,
                                         fast_observer_decay_rate=base.
                                         fast_observer_decay_rate * 1.5)]
        if robust:
            variants += [dataclasses.replace(base, robust=k) for k in ("common", "vertex")
                         if k != "vertex" or base.n_modes <= MAX_VERTEX_MODES]
        for c in variants:
            if s.elapsed() > budget:
                break
            s.evaluate(c)
    chosen = _first_passing(s, ranked(), budget)
    # 4. nothing yet: the best candidates with a still faster slow observer (the ones
    #    certified linearly that failed a nonlinear run -- the tip residual, the final
    #    error at the light or heavy arm --, else the best one)
    leads = [r for r in ranked() if r["worst_decay"] >= MIN_DECAY_RATE and
             r.get("nonlinear")][:2] or ranked()[:1]
    if chosen is None and leads and s.elapsed() < budget:
        for lead in leads:
            for f in (2.0, 4.0):
                if s.elapsed() > budget:
                    break
                s.evaluate(_choice_of(lead, slow_observer_factor=f *
                                      lead.get("slow_observer_factor", 1.0)))
        chosen = _first_passing(s, [r for r in ranked() if "nonlinear" not in r], budget)
    # 5. nothing certified within the voltage limit, and the limit shaped the fast loop:
    #    let the amplifier saturate during the maneuver (SATURATION_FACTORS)
    if chosen is None and s.elapsed() < budget:
        chosen = _saturating_stage(s, req, ranked(), budget)
    return s, chosen


def _first_passing(s, rows, budget):
    """The first of the (ranked) rows certified linearly that passes the nonlinear runs."""
    for row in rows:
        if row["worst_decay"] < MIN_DECAY_RATE:
            break
        if s.nonlinear(row):
            return row
        if s.elapsed() > 2 * budget:
            break
    return None


def _saturating_stage(s, req, ranked, budget):
    """Saturating candidates of the leading rows (their mode count, bandwidth and
    robustness; the requirements' fast-loop targets); the first certified one or None.
    Tried only when the voltage limit relaxed a leading row's fast loop."""
    leads = []
    for r in ranked[:4]:
        key = (r["n_modes"], r["bandwidth"], r["robust"], r.get("slow_observer_factor", 1.0))
        if r["decay_rate"] < req.decay_rate * (1 - 1e-9) and key not in leads:
            leads.append(key)
    met = set()  # leads whose fast loop met the targets: a higher voltage changes nothing
    for factor in SATURATION_FACTORS:
        for lead in leads[:2]:
            if lead in met:
                continue
            if s.elapsed() > 1.5 * budget:
                return None
            n, bandwidth, robust, slow = lead
            row = s.evaluate(_Choice(n, bandwidth, req.decay_rate, req.min_damping,
                                     req.fast_observer_decay_rate, robust, factor, slow))
            if row["decay_rate"] >= req.decay_rate * (1 - 1e-9):
                met.add(lead)
            if row["worst_decay"] is not None and row["worst_decay"] >= MIN_DECAY_RATE \
                    and s.nonlinear(row):
                return row
    return None


def _binding(row, req):
    """The constraint nearest its limit in a certified row."""
    runs = row.get("nonlinear") or []
    ratios = {"worst-case decay": MIN_DECAY_RATE / max(row["worst_decay"], 1e-12)}
    if runs:
        ratios["PZT voltage"] = max(r["peak_voltage"] for r in runs) / req.voltage_limit
        ratios["motor torque"] = max(r["peak_torque"] for r in runs) / req.torque_limit
        ratios["final error"] = max(r["final_error"] for r in runs) / req.final_error
        ratios["boundary-layer time"] = max(r["sigma_out_time"] for r in runs) / \
            req.settling_time
    name = max(ratios, key=ratios.get)
    return f"{name} ({100 * ratios[name]:.0f} % of its limit)"


def auto_design(arm, requirements=None, *, plant_modes=10, max_modes=4,
                interior_points=INTERIOR_POINTS, time_budget=60.0, suggest=True,
                schedule=None):
    """Search the design choices and return the best certified design.

    Parameters
    ----------
    arm : ArmParameters
        The arm (its values are the design arm's; the requirements' box varies them).
    requirements : DesignRequirements, optional
        Default ``DesignRequirements()``: every choice derived from the arm.
    plant_modes : int, optional
        Modes of the validation plant (default 10; more than ``max_modes``).
    max_modes : int, optional
        Largest design-model mode count tried (default 4).
    interior_points : int, optional
        Interior points of the box sampled by the linearised certification.
    time_budget : float, optional
        CPU time [s] after which no new candidate is started (the nonlinear runs of the
        best ones still finish).
    suggest : bool, optional
        When nothing certifies, confirm the suggested changes by running the search with
        each (default True).
    schedule : 'auto', sequence of float or sequence of (float, dict, bool), optional
        Return a design scheduled on the payload instead of one design (no search):
        ``'auto'`` the default pair :data:`~smartbeam.design.PAYLOAD_SCHEDULE`; payload
        split points [kg] (increasing, > 0) the intervals between them, each below the
        last point with the light interval's keywords of ``PAYLOAD_SCHEDULE`` and the
        last (open) with its robust design; or a full schedule of
        :func:`~smartbeam.design.design_scheduled`. The design model has
        ``min(3, max_modes)`` modes; every design has the requirements' voltage limit,
        the robust ones the requirements' box (default
        :func:`~smartbeam.design.default_uncertainty`), and
        :func:`~smartbeam.studies.certify_scheduled` certifies the schedule over that box
        on the validation plant (``plant_modes``) at the requirements' sample rate:
        worst linearised decay >= 2 1/s on every interval widened by the estimate's
        tolerance, and every switch transient within the residual it replaces. The
        requirements' other fields (sensors, computation delay, the nonlinear checks)
        are not used on this path.

    Returns
    -------
    AutoDesignResult or ScheduledDesign
        With ``schedule``: the certified :class:`~smartbeam.design.ScheduledDesign`,
        its ``certificate`` recording what was proved.

    Raises
    ------
    NoCertifiedDesignError
        No candidate is certified: its ``limits`` give the physical limit with numbers,
        its ``changes`` the smallest changes that work (each confirmed by a search).
        With ``schedule``: a piece of the schedule failed its certificate (the message
        gives each interval's worst decay and the switch points that failed; ``limits``
        holds the certificate's summary).
    ValueError
        A bad argument (named).

    See Also
    --------
    smartbeam.DesignRequirements, smartbeam.design_all, smartbeam.certify_loop

    Examples
    --------
    >>> import smartbeam
    >>> arm = smartbeam.ArmParameters.paper()
    >>> req = smartbeam.DesignRequirements(sample_rate=2000.0)
    >>> result = auto_design(arm, req, plant_modes=5, max_modes=2)  # doctest: +SKIP
    >>> print(result.table_text())  # doctest: +SKIP

    A design scheduled on the payload (light arms below 0.1 kg, the robust design above):

    >>> sched = auto_design(arm, req, plant_modes=5, max_modes=2,
    ...                     schedule=[0.1])  # doctest: +SKIP
    >>> sched.breakpoints, sched.certificate["held"]  # doctest: +SKIP
    ((0.1,), True)
    """
    if not isinstance(arm, ArmParameters):
        raise InputTypeError(f"arm must be an ArmParameters, got {type(arm).__name__}")
    if requirements is None:
        requirements = DesignRequirements()
    if not isinstance(requirements, DesignRequirements):
        raise InputTypeError(f"requirements must be a DesignRequirements, got "
                             f"{type(requirements).__name__}")
    if not (isinstance(max_modes, int) and 1 <= max_modes < plant_modes):
        raise ValueError(f"max_modes must be an integer from 1 to plant_modes - 1 = "
                         f"{plant_modes - 1}, got {max_modes!r}")
    if schedule is not None:
        return _auto_scheduled(arm, requirements, schedule, plant_modes, max_modes)
    start = time.process_time()
    arm, req, search, chosen = _searched(arm, requirements, plant_modes, max_modes,
                                         interior_points, time_budget)
    table = [{k: v for k, v in r.items() if k not in ("design", "loop", "decays", "error")}
             for r in search.table]
    if chosen is None:
        search_time = time.process_time() - start
        limits = physical_limits(arm, req, search)
        changes = _suggestions(arm, requirements, req, search, plant_modes, max_modes,
                               interior_points, time_budget,
                               needed_voltage=limits["pzt_authority"]["needed_voltage"]
                               ) if suggest else []
        text = "; ".join(v["text"] for v in limits.values())
        fix = "; ".join(c["text"] for c in changes) or "no single change tried certifies"
        raise NoCertifiedDesignError(
            f"no certified design for this arm and these requirements: {text}. What works: "
            f"{fix}", limits=limits, changes=changes, table=table, search_time=search_time)
    design = chosen["design"]
    relaxed = {}
    used = design.requirements
    if used is not None and used.uncertainty != req.uncertainty:
        # the file records the box the design is certified over (the spec every reader
        # uses: montecarlo draws from it, robust analyses it), not the empty box a
        # nominal candidate is designed with
        used = dataclasses.replace(used, uncertainty=req.uncertainty)
        design = dataclasses.replace(design, metadata=dataclasses.replace(
            design.metadata, requirements=used))
    for name in ("decay_rate", "min_damping"):
        asked, got = getattr(req, name), getattr(used, name)
        if got < asked * (1 - 1e-9):
            relaxed[name] = (asked, got)
    return AutoDesignResult(
        design=design, requirements=req, worst_decay=chosen["worst_decay"],
        worst_point=search.points[chosen["worst_index"]][1], nonlinear=chosen["nonlinear"],
        binding=_binding(chosen, used), relaxed=relaxed, table=table,
        search_time=time.process_time() - start)


def _searched(arm, requirements, plant_modes, max_modes, interior, budget):
    """The search of :func:`auto_design`: (arm, resolved requirements, search, the
    chosen row or None)."""
    req = requirements.resolve(arm, split(FlexibleArm(arm, min(3, max_modes))))
    if req.voltage_limit != arm.voltage_limit:
        # the requirements' limit is the amplifier's: the plants flown clip v_pa there
        # (a loop clips at the lower of the design's and its plant's limit)
        arm = dataclasses.replace(arm, voltage_limit=req.voltage_limit)
    # a cheap physical limit first: the rigid-body torque of the move at the box's
    # heaviest arm, plus the disturbance, above the motor's limit -- no design can fly it
    hard = _rigid_torque_needed(arm, req) > req.torque_limit
    search, chosen = _run_search(arm, req, plant_modes, max_modes, interior,
                                 0.0 if hard else budget, skip=hard)
    return arm, req, search, chosen


def _schedule_entries(schedule):
    """``schedule`` of :func:`auto_design` as a schedule of :func:`design_scheduled`."""
    if isinstance(schedule, str):
        if schedule != "auto":
            raise ValueError(f"schedule must be 'auto', payload split points [kg] or a "
                             f"schedule of design_scheduled, got {schedule!r}")
        return PAYLOAD_SCHEDULE
    entries = list(schedule) if np.iterable(schedule) else None
    if entries and all(isinstance(e, (tuple, list)) for e in entries):
        return entries  # a full schedule: design_scheduled checks it
    if not entries or not all(isinstance(e, (int, float)) and not isinstance(e, bool)
                              for e in entries):
        raise ValueError(f"schedule must be 'auto', payload split points [kg] or a "
                         f"schedule of design_scheduled, got {schedule!r}")
    cuts = [float(e) for e in entries]
    if not all(math.isfinite(c) and c > 0 for c in cuts) or \
            any(b >= c for b, c in itertools.pairwise(cuts)):
        raise ValueError(f"schedule's payload split points must be increasing and > 0 "
                         f"[kg], got {cuts}")
    light, heavy = PAYLOAD_SCHEDULE[0], PAYLOAD_SCHEDULE[-1]
    return [(c, dict(light[1]), light[2]) for c in cuts] + \
        [(math.inf, dict(heavy[1]), heavy[2])]


def _auto_scheduled(arm, requirements, schedule, plant_modes, max_modes):
    """:func:`auto_design` with ``schedule``: design, certify, return or raise."""
    entries = _schedule_entries(schedule)
    req = requirements
    if req.uncertainty is not None and "tip_mass" not in uncertainty_box(
            req.uncertainty, arm, what="DesignRequirements.uncertainty").names:
        raise ValueError("schedule needs the requirements' uncertainty box to hold tip_mass "
                         "(the payload the schedule reads); give it a payload range or "
                         "leave it to the default box")
    model = split(FlexibleArm(arm, min(3, max_modes)))
    v_max = req.voltage_limit or arm.voltage_limit
    sched = design_scheduled(model, entries, v_max=v_max, uncertainty=req.uncertainty)
    cert, sched = certify_scheduled(sched, req.uncertainty, plant_modes=plant_modes,
                                    sample_rate=req.sample_rate)
    if cert.held:
        return sched
    pieces = [f"interval {iv['payload'][0]:.3g}-{iv['payload'][1]:.3g} kg: worst decay "
              f"{iv['worst_decay']:.3g} 1/s" for iv in cert.intervals]
    failed = [s for s in cert.switch if not s["held"]]
    text = "; ".join(pieces)
    if failed:
        s = max(failed, key=lambda p: p["transient_bound_mm"] / p["residual_replaced_mm"])
        text += (f"; {len(failed)} of {len(cert.switch)} switch points exceed the residual "
                 f"they replace (worst: bound {s['transient_bound_mm']:.3g} mm against "
                 f"{s['residual_replaced_mm']:.3g} mm at {_point_text(s['values'])})")
    raise NoCertifiedDesignError(
        f"the scheduled design is not certified (target {cert.target:.3g} 1/s over the "
        f"box, switch transients within the residual they replace): {text}. Change the "
        f"split points or the failing interval's design keywords",
        limits={"schedule": cert.to_dict()}, changes=[], table=[])


# ------------------------------------------------------------------- physical limits
def physical_limits(params, req, search=None):
    """The arm's physical limits for the requirements, with numbers.

    Parameters
    ----------
    params : ArmParameters
    req : DesignRequirements
        Resolved.
    search : optional
        A finished search (its table adds the spillover mode and the PZT authority it
        found).

    Returns
    -------
    dict
        ``pzt_authority``, ``motor_torque``, ``sample_rate``, ``time_scale``; each a dict
        of numbers and a ``text``.
    """
    traj = req.maneuver
    model = split(FlexibleArm(params, 2))
    box = req.uncertainty
    hi = rigid_inertia_range(params, box)[1] if box is not None and box.dim else \
        model.slow_inertia
    torque = hi * traj.peak_acceleration + req.reaction_torque + req.disturbance_bound
    out = {"motor_torque": {
        "needed": torque, "limit": req.torque_limit,
        "text": f"the maneuver needs {torque:.3g} N m of motor torque at the heaviest arm "
                f"({hi:.3g} kg m^2; limit {req.torque_limit:.3g} N m)"}}
    omega_1 = model.slowest_fast_frequency
    out["time_scale"] = {
        "first_mode_hz": omega_1 / (2 * math.pi), "bandwidth": req.bandwidth,
        "ratio": req.bandwidth / omega_1,
        "text": f"time-scale separation: bandwidth {req.bandwidth:.3g} rad/s is "
                f"{req.bandwidth / omega_1:.2g} x the first flexible frequency "
                f"{omega_1:.3g} rad/s"}
    # the most damping of mode 1 the patch gives within v_max at the worst point
    auth = _pzt_authority(params, req, box)
    zeta_1, zeta_0 = auth["mode1_damping"], auth["structural_damping"]
    if zeta_1 <= zeta_0 * 1.01:
        what = (f"within {req.voltage_limit:.3g} V the patch adds no measurable damping to "
                f"mode 1 at the worst arm of the box (its structural damping ratio "
                f"{zeta_0:.3g})")
    else:
        what = (f"within {req.voltage_limit:.3g} V the patch damps mode 1 to at most "
                f"{zeta_1:.3g} at the worst arm of the box ({zeta_0:.3g} structural, "
                f"+{zeta_1 - zeta_0:.2g} from the patch)")
    if auth["needed_voltage"] is not None:
        what += (f"; the asked fast loop (decay {req.decay_rate:.3g} 1/s, damping "
                 f"{req.min_damping:.3g}) needs {auth['needed_voltage']:.4g} V")
    out["pzt_authority"] = dict(auth, v_max=req.voltage_limit, text=f"PZT authority: {what}")
    rows = search.table if search is not None else []
    spill = [r for r in rows if r.get("limit") == "spillover" and r.get("mode")]
    if spill:
        mode = min(r["mode"] for r in spill)
        freq = FlexibleArm(params, max(mode, 2) + 1).natural_frequencies()[mode - 1]
        out["sample_rate"] = {
            "mode": mode, "mode_hz": freq, "sample_rate": req.sample_rate,
            "text": f"spillover into plant mode {mode} ({freq:.4g} Hz), which the design "
                    f"model leaves out, at {req.sample_rate:.4g} Hz"}
    else:
        out["sample_rate"] = {"sample_rate": req.sample_rate,
                              "text": f"sampling at {req.sample_rate:.4g} Hz"}
    return out


def _authority_arms(params, box):
    """The lightest and heaviest arms of the box, each with its weakest patch and least
    structural damping (the vertices of extreme rigid inertia, then smallest |d31| and
    modal damping): (params, the vertex's values) pairs."""
    if box is None or not box.dim:
        return [(params, {})]
    rows = []
    for v in box.vertices():
        p = apply_plant_values(params, v)
        patch = p.actuator
        rows.append((FlexibleArm(p, 1).rigid_inertia,
                     abs(patch.d31) if patch is not None else 0.0,
                     p.modal_damping if p.uniform_damping else 0.0, p, v))
    light = min(r[0] for r in rows)
    heavy = max(r[0] for r in rows)
    pick = []
    for m in (light, heavy):
        same = [r for r in rows if math.isclose(r[0], m, rel_tol=1e-9)]
        pick.append(min(same, key=lambda r: (r[1], r[2]))[3:])
    return pick


def _pzt_authority(params, req, box):
    """The patch's authority on mode 1 at the box's worst arms (:func:`_authority_arms`):
    the largest mode-1 damping ratio a 1-mode fast feedback reaches within v_max
    (bisection on the pole region's damping, from the structural damping up), the
    structural damping itself, and the peak voltage the asked fast-loop targets need."""
    worst = None
    for p, values in _authority_arms(params, box):
        model = split(FlexibleArm(p, 1))
        omega = float(model.slowest_fast_frequency)
        problem = FastFeedbackProblem(model, trajectory=sizing_trajectory(req.maneuver, model))
        poles = np.linalg.eigvals(np.asarray(model.fast.A, dtype=float))
        zeta_0 = float(np.min(-poles.real / np.maximum(np.abs(poles), 1e-300)))

        def fits(zeta, problem=problem, omega=omega):
            try:
                problem.design(decay_rate=zeta * omega, min_damping=zeta,
                               v_max=req.voltage_limit, objective="feasibility")
                return True
            except (DesignInfeasibleError, ValueError):
                return False

        lo, hi = max(zeta_0, 1e-6) * 0.999, 0.9
        if fits(hi):
            lo = hi
        for _ in range(8):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        needed = None
        try:
            problem.design(decay_rate=req.decay_rate, min_damping=req.min_damping,
                           v_max=req.voltage_limit, objective="feasibility")
        except DesignInfeasibleError as err:
            needed = err.relaxations.get("v_max")
        except ValueError:
            pass
        out = {"mode1_damping": float(lo), "structural_damping": zeta_0,
               "needed_voltage": None if needed is None else float(needed),
               "point": {k: float(v) for k, v in values.items()}}
        if worst is None or out["mode1_damping"] - out["structural_damping"] < \
                worst["mode1_damping"] - worst["structural_damping"]:
            worst = out
    return worst


#: The drive field [V/m] a suggested voltage limit stays within: about the coercive
#: field of soft PZT, where a patch depoles (see :meth:`ArmParameters.check`).
MAX_DRIVE_FIELD = 1e6


def _suggestions(params, asked, req, search, plant_modes, max_modes, interior, budget,
                 needed_voltage=None):
    """The smallest changes that work, each confirmed by a shorter search: a slower move,
    a narrower payload range, a higher voltage (1.5 times, then the peak the asked fast
    loop needs, when the patch stands that field)."""
    traj = req.maneuver
    tries = []
    for factor in (1.5, 2.0, 3.0):
        t_f = traj.t_f * factor
        move = dataclasses.replace(traj, t_f=t_f)
        tries.append(("t_f", t_f, f"fly the move in t_f = {t_f:.3g} s (now {traj.t_f:.3g} s; "
                                  f"smartbeam design --t-f {t_f:.3g})",
                      asked.replace(maneuver=move), params))
    box = req.uncertainty
    if box is not None and "tip_mass" in box.names:
        i = box.names.index("tip_mass")
        low = 0.5 * (box.low[i] + box.high[i])
        narrow = dict(box.as_mapping(), tip_mass=(low, box.high[i]))
        tries.append(("tip_mass", low, f"narrow the payload range to {low:.3g}-"
                                       f"{box.high[i]:.3g} kg (--range tip_mass="
                                       f"{low:.3g},{box.high[i]:.3g})",
                      asked.replace(uncertainty=narrow), params))
    v = 1.5 * req.voltage_limit
    tries.append(("voltage_limit", v, f"raise the voltage limit to {v:.4g} V (--v-max {v:.4g})",
                  asked.replace(voltage_limit=v), params))
    patch = params.actuator
    if needed_voltage is not None and patch is not None:
        v = float(f"{1.02 * needed_voltage:.3g}")
        if 1.5 * req.voltage_limit < v <= MAX_DRIVE_FIELD * patch.thickness:
            tries.append(("voltage_limit", v, f"raise the voltage limit to {v:.4g} V, the "
                                              f"peak the asked fast loop needs (--v-max "
                                              f"{v:.4g})", asked.replace(voltage_limit=v),
                          params))
    found = []
    for change, value, text, new_req, new_params in tries:
        if found and change == found[-1]["change"]:
            continue  # the smallest of this kind already works
        # the search alone (a refusal's physical limits are not needed here)
        chosen = _searched(new_params, new_req, plant_modes, max_modes, interior,
                           budget / 3)[3]
        if chosen is None:
            continue
        found.append({"change": change, "value": value, "text": text,
                      "worst_decay": chosen["worst_decay"]})
    return found
