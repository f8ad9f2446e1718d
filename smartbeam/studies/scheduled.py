"""Run and certify a design scheduled on the payload (:class:`~smartbeam.design.ScheduledDesign`).

* :func:`estimate_rigid_inertia`: the arm's rigid inertia from the hub's response to the
  torque, by least squares on the integrated equation of motion
  ``int_0^t tau = M_tt theta_dot(t) + c t`` (angular momentum about the hub; ``c`` the
  torque spent on an unknown constant load, minus the disturbance torque), with the
  commanded torque and the slow observer's rate estimate over the acceleration phase:
  what the controller itself knows.
* :func:`simulate_scheduled`: the maneuver flown by the design that serves the whole
  box until ``estimate_fraction * t_f``; there the payload is estimated (plus an
  injected error, to test the rule), the interval's design is selected and takes over
  for the rest of the run, with every state of the loop (plant, both observers, the
  held inputs) carried over: one switch, bumpless in the states. The run that never
  switches and the run of the selected design from the start are simulated beside it;
  their differences are the switch's transient and the residual it replaces.
* :func:`certify_scheduled`: each interval's design over the part of the box whose
  equivalent payload (:meth:`ScheduledDesign.equivalent_payload`) lies within the
  estimate's tolerance of the interval (covered by sub-boxes, each analysed by
  :func:`robust_analysis`), the starting design over the whole box, and the switch on
  the design maneuver at the corners of those sub-boxes: a Lyapunov bound on the tip
  transient the switch starts, against the residual vibration of the design it
  replaces.
* :func:`plot_scheduled_run`: the three runs' tip deflection and voltage.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import scipy.linalg

from .. import _validate
from .._lazy import control, mpl_figure
from ..design.scheduled import ScheduledDesign
from ..design.uncertainty import apply_plant_values, default_uncertainty, uncertainty_box
from ..exceptions import InputTypeError, SimulationDivergedError
from ..loop.certify import check_loop
from ..loop.engine import COMPILED_AVAILABLE, resolve_engine
from ..loop.factory import build_loop
from ..loop.layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE
from ..loop.metrics import relative_settling_times
from ..loop.simulation import (
    compiled_block,
    diverged,
    numpy_block,
    response,
    run_parameters,
    setup_run,
)
from ..model.arm import FlexibleArm
from ..trajectory import QuinticTrajectory
from .robust import robust_analysis

__all__ = ["ScheduleCertificate", "ScheduledRun", "certify_scheduled",
           "estimate_rigid_inertia", "plot_scheduled_run", "simulate_scheduled"]

#: The parameters the rigid inertia depends on (besides the payload).
_INERTIA_PARAMETERS = ("hub_inertia", "tip_inertia", "density")


def estimate_rigid_inertia(time, torque, rate, *, load=False):
    """Least-squares rigid inertia from a torque record and the hub rate.

    The angular momentum about the hub axis obeys ``d/dt (M_tt theta_dot + M_tq q_dot)
    = tau + d`` (``d`` a disturbance torque); integrated from rest,
    ``int_0^t tau = M_tt theta_dot - d t`` up to the flexible modes' momentum
    ``M_tq q_dot`` (small over a smooth acceleration). Fitting ``M_tt`` (and a constant
    ``-d``) to the record needs no differentiation.

    Parameters
    ----------
    time : array_like
        Sample times [s], equally spaced, from the start of the move (at rest).
    torque : array_like
        The torque held over each sample [N m] (zero-order hold: its integral to
        ``time[k]`` is the sum of the earlier samples times the step).
    rate : array_like
        Hub rate at each sample [rad/s] (the slow observer's estimate).
    load : bool, optional
        Fit a constant load torque too (default False: over one acceleration phase the
        load and the inertia are nearly collinear, and the fit trades one for the other).

    Returns
    -------
    dict
        ``rigid_inertia`` [kg m^2], ``load_torque`` [N m] (the torque spent on the
        load, ``-d``; 0 without ``load``),
        ``residual_rms`` [N m s] and ``samples``.

    Raises
    ------
    ValueError
        If the record is shorter than 3 samples, not equally spaced, or the rate never
        moves.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 1.0, 1e-3)
    >>> tau = 0.3 * np.sin(np.pi * t)                # on a rigid body of 0.3 kg m^2
    >>> rate = np.r_[0.0, np.cumsum(tau[:-1]) * 1e-3] / 0.3
    >>> round(estimate_rigid_inertia(t, tau, rate)["rigid_inertia"], 9)
    0.3
    """
    t = np.asarray(time, dtype=float).ravel()
    u = np.asarray(torque, dtype=float).ravel()
    w = np.asarray(rate, dtype=float).ravel()
    if not (t.size == u.size == w.size) or t.size < 3:
        raise ValueError("time, torque and rate must be records of the same length, at least 3 "
                         "samples")
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=0.0) or not dt[0] > 0:
        raise ValueError("time must be equally spaced and increasing")
    momentum = np.r_[0.0, np.cumsum(u[:-1]) * dt[0]]
    x = w - w[0]
    if not np.any(np.abs(x) > 0):
        raise ValueError("rate never moves: the record holds no inertia")
    cols = [x, t - t[0]] if load else [x]
    a = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(a, momentum, rcond=None)
    resid = momentum - a @ coef
    return {"rigid_inertia": float(coef[0]), "load_torque": float(coef[1]) if load else 0.0,
            "residual_rms": float(np.sqrt(np.mean(resid ** 2))), "samples": int(t.size)}


@dataclasses.dataclass(frozen=True)
class ScheduledRun:
    """One maneuver of a scheduled design (see :func:`simulate_scheduled`).

    Attributes
    ----------
    response : control.TimeResponseData
        The scheduled run (outputs as :meth:`SampledLoop.simulate`).
    no_switch, selected_only : control.TimeResponseData or None
        The run that stays on the starting design, and the selected design's run from
        the start (None when the selected design is the starting one: no switch).
    estimate : dict
        :func:`estimate_rigid_inertia`'s result plus ``payload`` (its payload [kg]),
        ``payload_error`` (the error injected [kg]), ``payload_used`` (what the rule
        read), ``true_payload`` and ``true_equivalent_payload`` [kg].
    selected : int
        The design the rule chose.
    switch_time : float
        When it took over [s].
    switch : dict
        ``torque_jump_Nm`` and ``voltage_jump_V`` (the commands at the switch less
        those the starting design would have given), ``transient_peak_mm`` (the
        switch's transient: max |tip difference| from the selected design's own run
        after t_f), ``difference_at_switch_mm`` (the same from the switch on: it starts
        at the two designs' difference in tracking), ``residual_replaced_mm`` (max |tip|
        of the run without the switch after t_f) and ``residual_mm`` (the scheduled
        run's, after t_f); zeros and NaN without a switch.
    metrics : dict
        ``tip_settling_time_05pct_s`` and ``tip_settling_time_2pct_s`` [s], ``peak_voltage_V``
        and ``peak_torque_Nm`` of the scheduled run.
    certificates : tuple of LoopCertificate or None
        Per design, its loop's certificate on the plant flown: the starting and the
        selected design's (None for the others and with ``certify='off'``).
    """

    response: object
    no_switch: object
    selected_only: object
    estimate: dict
    selected: int
    switch_time: float
    switch: dict
    metrics: dict
    certificates: tuple = ()


def _loops(sched, params, plant_params, plant_modes, sample_rate, pzt):
    loops = [build_loop(d, params, plant_modes=plant_modes, plant_params=plant_params,
                        sample_rate=sample_rate, pzt=pzt, certify="off")
             for d in sched.designs]
    def shape(loop):
        lay = loop.step_layout
        return (lay.n_plant, lay.n_held, lay.n_delay, lay.n_states,
                tuple(loop.fast_channel.state_labels))

    for i, loop in enumerate(loops):
        loop.require_default_options("simulate_scheduled")
        if shape(loop) != shape(loops[0]):
            raise ValueError(f"the designs of the schedule must share one loop layout "
                             f"(design model and loop options): design {i} has states "
                             f"{shape(loop)} against {shape(loops[0])}")
    return loops


def _segments(loops, order, switch_step, trajectory, t_end, dist, engine):
    """Run ``loops[order[0]]`` up to ``switch_step``, then the loop ``order[1](hist)``
    returns (a callable of the history so far, or an index) to the end."""
    used = resolve_engine(engine, available=COMPILED_AVAILABLE)
    compiled = used == "compiled"
    first = loops[order[0]]
    n_steps, _, dist, hist = setup_run(first, trajectory, t_end, dist, None)
    lay = first.step_layout
    n_x, n_p = lay.n_states, lay.n_plant
    sig = np.empty(hist.shape[0])
    t_all = np.arange(n_steps + 1) * first.dt
    ref = trajectory.sample(t_all)
    noise, torque = dist.sample(t_all)
    limit, tip_limit = 100.0, float(first.plant.params.beam.length)
    switch_step = min(max(int(switch_step), 0), n_steps)
    chosen = order[0]
    start = 0
    for seg in range(2):
        if seg == 1:
            chosen = order[1](hist[:switch_step + 1]) if callable(order[1]) else order[1]
            start = switch_step
        loop = loops[chosen]
        stop = switch_step if seg == 0 else n_steps + 1
        if stop <= start:
            continue
        step = loop.step_layout.step_matrix
        par = run_parameters(loop, dist)
        sto, current = False, False
        y = loop.step_layout.C @ hist[start, :n_x]  # the outputs of the carried state
        arrays = [np.ascontiguousarray(r[start:stop], dtype=float)
                  for r in (*ref, noise, torque)]
        last = n_steps - start
        buf, sbuf = hist[start:], sig[start:]
        if compiled:
            yv = np.array(y, dtype=float)
            bad = compiled_block(step, n_x, buf, sbuf, yv, *arrays, np.array(par), sto, current,
                                 last, limit, tip_limit)
            y = yv
        else:
            bad, y = numpy_block(step, n_x, buf, sbuf, y.tolist(),
                                 *(a.tolist() for a in arrays), par, sto, current, last,
                                 limit, tip_limit)
        if bad >= 0:
            diverged(loop, (start + bad) * loop.dt, buf[bad, :n_p], float(y[0]), float(y[6]),
                     limit)
    if not np.all(np.isfinite(hist)):
        raise SimulationDivergedError("the scheduled run left the finite numbers",
                                      time=math.nan, state=hist[-1, :n_p])
    theta_d, theta_d_dot, _ = ref
    return response(loops[chosen], t_all, hist, sig, theta_d, theta_d_dot, used), \
        chosen, hist


def simulate_scheduled(sched, params=None, *, plant_params=None, trajectory=None,
                       t_end=None, payload_error=0.0, pzt=True,
                       plant_modes=DEFAULT_PLANT_MODES, sample_rate=DEFAULT_SAMPLE_RATE,
                       disturbances=None, engine="auto", compare=True, certify="raise"):
    """Fly a maneuver with a scheduled design: estimate, select, switch once.

    Parameters
    ----------
    sched : ScheduledDesign
    params : ArmParameters, optional
        The design arm (default the schedule's).
    plant_params : ArmParameters, optional
        The plant flown (default ``params``).
    trajectory : QuinticTrajectory, optional
        Default the paper's maneuver.
    t_end : float, optional
        Default ``t_f + 3`` s.
    payload_error : float, optional
        Added to the payload estimate before the rule reads it [kg] (default 0).
    pzt : bool, optional
        False: every design's motor-only loop (the comparison of the PZT's payoff).
    plant_modes, sample_rate : optional
        Validation plant modes and loop rate [Hz].
    disturbances : Disturbances, optional
    engine : {'auto', 'numpy', 'compiled'}, optional
    compare : bool, optional
        Also simulate the run without the switch and the selected design's own run
        (default True; they give :attr:`ScheduledRun.switch`).
    certify : {'raise', 'warn', 'off'}, optional
        Check the loops flown on the plant flown, as :func:`~smartbeam.build_loop`
        does: the starting design's before the run, the selected one's at the switch
        (default 'raise': an unstable loop raises; 'warn' warns; 'off' skips). Their
        :class:`LoopCertificate` are in :attr:`ScheduledRun.certificates`.

    Returns
    -------
    ScheduledRun

    Raises
    ------
    SimulationDivergedError
        If a run diverges.
    UnstableLoopError
        If a loop flown is unstable on the plant flown (``certify='raise'``).

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> light = smartbeam.default_design(model)
    >>> heavy = smartbeam.default_design(model, bandwidth=5.0)
    >>> sched = smartbeam.ScheduledDesign((light, heavy), breakpoints=(0.1,), start=1)
    >>> run = simulate_scheduled(sched, plant_modes=4, sample_rate=2000.0, t_end=2.5,
    ...                          compare=False)
    >>> run.selected, run.switch_time, abs(run.estimate["payload"]) < 0.02
    (0, 1.0, True)
    """
    if not isinstance(sched, ScheduledDesign):
        raise InputTypeError(f"sched must be a ScheduledDesign, got {type(sched).__name__}")
    params = sched.params if params is None else params
    plant_params = params if plant_params is None else plant_params
    trajectory = QuinticTrajectory.paper() if trajectory is None else trajectory
    if not isinstance(trajectory, QuinticTrajectory):
        raise InputTypeError(f"trajectory must be a QuinticTrajectory, got "
                             f"{type(trajectory).__name__}")
    payload_error = _validate.real("payload_error", payload_error)
    loops = _loops(sched, params, plant_params, plant_modes, sample_rate, pzt)
    certificates = [None] * len(loops)
    certificates[sched.start] = check_loop(loops[sched.start], certify=certify, stacklevel=2)
    first = loops[sched.start]
    t_switch = sched.estimate_fraction * trajectory.t_f
    if t_end is not None and not _validate.real("t_end", t_end) > t_switch:
        raise ValueError(f"t_end must be after the payload estimate at {t_switch:g} s "
                         f"(estimate_fraction x t_f), got {t_end:g} s")
    k_s = round(t_switch * first.sample_rate)
    n_p = first.step_layout.n_plant
    n_x = first.step_layout.n_states
    estimate = {}

    def choose(hist):
        t = np.arange(hist.shape[0] - 1) * first.dt
        est = estimate_rigid_inertia(t, hist[:-1, n_x], hist[:-1, n_p + 1])
        est["payload"] = sched.payload_of_inertia(est["rigid_inertia"])
        est["payload_error"] = payload_error
        est["payload_used"] = est["payload"] + payload_error
        estimate.update(est)
        chosen = sched.select(est["payload_used"])
        if chosen != sched.start:  # the loop that takes over, on the plant flown
            certificates[chosen] = check_loop(loops[chosen], certify=certify, stacklevel=4)
        return chosen

    res, chosen, hist = _segments(loops, (sched.start, choose), k_s, trajectory, t_end,
                                  disturbances, engine)
    estimate["true_payload"] = float(plant_params.tip_mass)
    estimate["true_equivalent_payload"] = sched.equivalent_payload(plant_params)
    t_f = trajectory.t_f
    nan = math.nan
    switch = {"torque_jump_Nm": 0.0, "voltage_jump_V": 0.0, "transient_peak_mm": 0.0,
              "difference_at_switch_mm": 0.0, "residual_replaced_mm": nan,
              "residual_mm": nan}
    no_switch = own = None
    tip = np.asarray(res.outputs["tip"])
    after = res.time >= t_f
    switch["residual_mm"] = 1e3 * float(np.max(np.abs(tip[after]))) if np.any(after) else nan
    if compare and chosen != sched.start:
        no_switch, _, hist0 = _segments(loops, (sched.start, sched.start), k_s, trajectory,
                                        t_end, disturbances, engine)
        own, _, _ = _segments(loops, (chosen, chosen), k_s, trajectory, t_end, disturbances,
                              engine)
        switch["torque_jump_Nm"] = float(hist[k_s, n_x] - hist0[k_s, n_x])
        switch["voltage_jump_V"] = float(hist[k_s, n_x + 2] - hist0[k_s, n_x + 2])
        diff = tip - np.asarray(own.outputs["tip"])
        switch["transient_peak_mm"] = 1e3 * float(np.max(np.abs(diff[after])))
        switch["difference_at_switch_mm"] = 1e3 * float(np.max(np.abs(diff[k_s:])))
        tip0 = np.asarray(no_switch.outputs["tip"])
        switch["residual_replaced_mm"] = 1e3 * float(np.max(np.abs(tip0[after])))
    settle = relative_settling_times(res.time, tip, t_f)
    metrics = {"tip_settling_time_05pct_s": settle["tip_settling_time_05pct_s"],
               "tip_settling_time_2pct_s": settle["tip_settling_time_2pct_s"],
               "peak_voltage_V": float(np.max(np.abs(res.outputs["v_pa"]))),
               "peak_torque_Nm": float(np.max(np.abs(res.outputs["tau"])))}
    return ScheduledRun(response=res, no_switch=no_switch, selected_only=own,
                        estimate=estimate, selected=int(chosen), switch_time=k_s * first.dt,
                        switch=switch, metrics=metrics,
                        certificates=tuple(certificates))


# ------------------------------------------------------------------ certificate
@dataclasses.dataclass(frozen=True)
class ScheduleCertificate:
    """What :func:`certify_scheduled` proved, with its numbers.

    Attributes
    ----------
    uncertainty : UncertaintyBox
        The box.
    intervals : list of dict
        Per design: ``index``, ``payload`` (its interval [kg]), ``equivalent_payload``
        (that interval widened by the tolerance), ``cells`` (each sub-box with its
        ``worst_decay`` -- the worst case :func:`robust_analysis` found, exact at its
        point --, ``lower_estimate`` and ``worst_values``), ``worst_decay`` [1/s].
    worst_decay : float
        The smallest of them [1/s]: the worst linearised decay over the box of the loop
        the rule runs (with any estimate within the tolerance).
    switch : list of dict
        Per point where a switch can happen (the corners of the sub-boxes of every
        design but the starting one): ``values``, ``to`` (the design switched to); on the
        loops linearised in their layers, flying the design maneuver:
        ``transient_peak_mm`` (the largest |tip| after t_f of the transient the switch
        starts: the selected loop's free response to the state mismatch at the switch,
        propagated exactly over 3 s), ``tail_bound_mm`` (a Lyapunov bound on that
        transient for all later time), ``transient_bound_mm`` (the larger: a bound for
        all t >= t_f), ``residual_replaced_mm`` (max |tip| after t_f of the starting
        design's loop, which the switch replaces) and ``held``: the bound is at most
        the residual.
    target : float
        The decay target [1/s] checked.
    held : bool
        ``worst_decay >= target`` and every switch point held.
    settings : dict
    """

    uncertainty: object
    intervals: list
    worst_decay: float
    switch: list
    target: float
    held: bool
    settings: dict

    def to_dict(self):
        """A JSON-ready summary (the schedule's ``certificate`` field)."""
        return {"uncertainty": self.uncertainty.to_dict(), "worst_decay": self.worst_decay,
                "target": self.target, "held": self.held,
                "intervals": [{k: v for k, v in iv.items() if k != "cells"}
                              | {"cells": [{"box": c["box"], "worst_decay": c["worst_decay"],
                                            "lower_estimate": c["lower_estimate"]}
                                           for c in iv["cells"]]}
                              for iv in self.intervals],
                "switch": [dict(s) for s in self.switch], "settings": dict(self.settings)}


def _cell(sched, ranges, sub, low, high):
    """The sub-box of the box ``ranges`` with the inertia parameters in ``sub`` and the
    payload range that covers every point whose equivalent payload is in ``[low, high]``
    (None if there is none)."""
    names = list(sub)
    # the equivalent payload is tip_mass + (the rest's inertia difference) / slope, and
    # the rest is affine in the other parameters: its extremes are at the corners
    rest = [sched.equivalent_payload(apply_plant_values(
        sched.params, {**dict(zip(names, corner, strict=True)), "tip_mass": 0.0}))
        for corner in itertools.product(*sub.values())]
    m_lo = max(ranges["tip_mass"][0], low - max(rest))
    m_hi = min(ranges["tip_mass"][1], high - min(rest))
    if m_hi < m_lo:
        return None
    cell = dict(ranges)
    cell.update(sub)
    cell["tip_mass"] = (m_lo, m_hi) if m_hi > m_lo else (m_lo, m_lo + 1e-6)
    return cell


def _cells(sched, box, low, high, slabs):
    """Sub-boxes of ``box`` covering its points whose equivalent payload is in
    ``[low, high]``: the inertia parameters split into ``slabs`` each, the payload range
    of each piece from :func:`_cell`; ``(sub-box, inertia ranges)`` pairs."""
    if "tip_mass" not in box.names:
        raise ValueError("the box must hold tip_mass (the payload the schedule reads)")
    ranges = box.as_mapping()
    others = [n for n in box.names if n in _INERTIA_PARAMETERS]
    pieces = [np.linspace(*ranges[n], slabs + 1) for n in others]
    out = []
    for idx in itertools.product(range(slabs), repeat=len(others)):
        sub = {n: (float(pieces[j][idx[j]]), float(pieces[j][idx[j] + 1]))
               for j, n in enumerate(others)}
        cell = _cell(sched, ranges, sub, low, high)
        if cell is not None:
            out.append((cell, sub))
    return out


def _halves(sub):
    """``sub`` with its widest range (relative to its own size) cut in two."""
    if not sub:
        return []
    name = max(sub, key=lambda n: (sub[n][1] - sub[n][0]) / max(abs(sub[n][1]), 1e-300))
    lo, hi = sub[name]
    mid = 0.5 * (lo + hi)
    return [{**sub, name: (lo, mid)}, {**sub, name: (mid, hi)}]


def _linear_run(loop, trajectory, t_end):
    """States and tip of the loop linearised in its layers, driven by the maneuver from
    rest (the exact discrete response)."""
    sys = loop.linearized_system()
    n = round(t_end * loop.sample_rate)
    t = np.arange(n + 1) * loop.dt
    pos, vel, acc = trajectory.sample(t)
    u = np.vstack([pos, vel, acc, np.zeros_like(t), np.zeros_like(t)])
    out = control.forced_response(sys, t, u, return_x=True)
    return t, np.asarray(out.states), sys


def _switch_point(loop_from, loop_to, trajectory, fraction, t_end):
    """The switch's tip transient on the linearised loops after t_f: a certified bound
    (exact over the record, a Lyapunov bound on what is left), and the residual of the
    loop it replaces."""
    t, x_from, _ = _linear_run(loop_from, trajectory, t_end)
    _, x_to, sys_to = _linear_run(loop_to, trajectory, t_end)
    k_s = round(fraction * trajectory.t_f * loop_from.sample_rate)
    k_f = round(trajectory.t_f * loop_from.sample_rate)
    a = np.asarray(sys_to.A)
    c_tip = np.asarray(sys_to.C)[1]
    # after the switch both runs follow the same reference with the selected loop, so
    # their difference is that loop's free response to the state mismatch at the switch:
    # e(k) = A^(k - k_s) e0
    e = x_from[:, k_s] - x_to[:, k_s]
    for _ in range(k_f - k_s):
        e = a @ e
    peak = 0.0
    for _ in range(t.size - k_f):
        peak = max(peak, abs(float(c_tip @ e)))
        e = a @ e
    # what is left after the record: V(e) = e' P e with A' P A - P = -I (in coordinates
    # scaled by the runs' state magnitudes) never grows, and |c e| <= sqrt(c P^-1 c' V)
    scale = np.maximum(np.max(np.abs(np.hstack([x_from, x_to])), axis=1), 1e-12)
    p = scipy.linalg.solve_discrete_lyapunov((a * scale[None, :] / scale[:, None]).T,
                                             np.eye(a.shape[0]))
    p = 0.5 * (p + p.T)
    eb, cb = e / scale, c_tip * scale
    tail = math.sqrt(max(float(eb @ p @ eb), 0.0) * max(float(cb @ np.linalg.solve(p, cb)),
                                                         0.0))
    bound = max(peak, tail)
    c_from = np.asarray(loop_from.linearized_system().C)[1]
    residual = float(np.max(np.abs(c_from @ x_from[:, k_f:])))
    return {"transient_bound_mm": 1e3 * bound, "transient_peak_mm": 1e3 * peak,
            "tail_bound_mm": 1e3 * tail, "residual_replaced_mm": 1e3 * residual,
            "held": bool(bound <= residual)}


def certify_scheduled(sched, uncertainty=None, *, target=2.0, slabs=3, refine=3, budget=60,
                      plant_modes=DEFAULT_PLANT_MODES, sample_rate=DEFAULT_SAMPLE_RATE,
                      trajectory=None, switch_points=True):
    """Certify a scheduled design on each interval and across the switch.

    Parameters
    ----------
    sched : ScheduledDesign
    uncertainty : mapping or UncertaintyBox, optional
        Default :func:`~smartbeam.design.default_uncertainty` of the schedule's arm.
    target : float, optional
        Decay rate the worst case must reach [1/s] (default 2).
    slabs : int, optional
        Pieces each inertia parameter's range is first cut into for the sub-boxes.
    refine : int, optional
        Times a sub-box whose worst case is below ``target`` may be cut in two (along
        its widest inertia parameter) and covered again (default 3): the covering
        overshoots the interval by one piece, less with each cut.
    budget : int, optional
        Evaluations of each sub-box's :func:`robust_analysis`.
    plant_modes, sample_rate : optional
        The validation loop.
    trajectory : QuinticTrajectory, optional
        The maneuver of the switch check (default the paper's).
    switch_points : bool, optional
        Check the switch (default True).

    Returns
    -------
    tuple of (ScheduleCertificate, ScheduledDesign)
        The certificate and the schedule with its summary recorded.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> light = smartbeam.default_design(model)
    >>> heavy = smartbeam.default_design(model, bandwidth=5.0)
    >>> sched = smartbeam.ScheduledDesign((light, heavy), breakpoints=(0.1,), start=1)
    >>> cert, sched = certify_scheduled(sched, {"tip_mass": (0.0, 0.2)}, budget=4,
    ...                                 plant_modes=4, sample_rate=2000.0,
    ...                                 switch_points=False)
    >>> len(cert.intervals), sched.certificate["target"]
    (2, 2.0)
    """
    if not isinstance(sched, ScheduledDesign):
        raise InputTypeError(f"sched must be a ScheduledDesign, got {type(sched).__name__}")
    target = _validate.real("target", target)
    slabs = _validate.integer("slabs", slabs, low=1)
    refine = _validate.integer("refine", refine, low=0)
    params = sched.params
    box = default_uncertainty(params) if uncertainty is None else \
        uncertainty_box(uncertainty, params)
    trajectory = QuinticTrajectory.paper() if trajectory is None else trajectory
    intervals, worst = [], math.inf
    tol = sched.tolerance
    for i, (low, high) in enumerate(sched.intervals):
        if i == sched.start:  # it flies every maneuver until the estimate
            cells = [(box.as_mapping(), {})]
            eq = (-math.inf, math.inf)
        else:
            eq = (low - tol, high + tol)
            cells = _cells(sched, box, eq[0], eq[1], slabs)
        loop = build_loop(sched.designs[i], params, plant_modes=plant_modes,
                          sample_rate=sample_rate, certify="off")
        rows = []
        queue = [(cell, sub, 0) for cell, sub in cells]
        while queue:
            cell, sub, depth = queue.pop(0)
            rep = robust_analysis(loop, params, cell, budget=budget, margin=False,
                                  maneuver=False, spillover_modes=())
            if rep.decay_upper_bound < target and depth < refine and sub:
                # the staircase of sub-boxes overshoots the interval by one piece: a
                # failing piece is cut in two and each half covered again
                queue += [(c, h, depth + 1) for h in _halves(sub)
                          if (c := _cell(sched, box.as_mapping(), h, *eq)) is not None]
                continue
            rows.append({"box": {k: [float(v[0]), float(v[1])] for k, v in cell.items()},
                         "worst_decay": float(rep.decay_upper_bound),
                         "lower_estimate": float(rep.decay_lower_estimate),
                         "worst_values": dict(rep.worst_case)})
        w = min((r["worst_decay"] for r in rows), default=math.inf)
        worst = min(worst, w)
        intervals.append({"index": i, "payload": [low, high], "equivalent_payload": list(eq),
                          "cells": rows, "worst_decay": w})
    switch = []
    if switch_points:
        start_loop = build_loop(sched.designs[sched.start], params, plant_modes=plant_modes,
                                sample_rate=sample_rate, certify="off")
        t_end = trajectory.t_f + 3.0
        for iv in intervals:
            if iv["index"] == sched.start:
                continue
            to_loop = build_loop(sched.designs[iv["index"]], params, plant_modes=plant_modes,
                                 sample_rate=sample_rate, certify="off")
            points = []
            for row in iv["cells"]:
                for corner in itertools.product(*row["box"].values()):
                    values = dict(zip(row["box"], corner, strict=True))
                    if values not in points:
                        points.append(values)
            for values in points:
                plant = apply_plant_values(params, values)
                a = start_loop.replace(plant=FlexibleArm(plant, plant_modes))
                b = to_loop.replace(plant=a.plant)
                rec = _switch_point(a, b, trajectory, sched.estimate_fraction, t_end)
                switch.append({"values": values, "to": iv["index"], **rec})
    held = bool(worst >= target and all(s["held"] for s in switch))
    cert = ScheduleCertificate(uncertainty=box, intervals=intervals, worst_decay=float(worst),
                               switch=switch, target=float(target), held=held,
                               settings={"slabs": slabs, "refine": refine, "budget": budget,
                                         "plant_modes": plant_modes,
                                         "sample_rate": sample_rate,
                                         "tolerance": tol})
    return cert, dataclasses.replace(sched, certificate=cert.to_dict())


def plot_scheduled_run(run, *, fig=None):
    """Tip deflection and PZT voltage of a scheduled run, the run without the switch and
    the selected design's own run, with the switch marked.

    Parameters
    ----------
    run : ScheduledRun
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(run, ScheduledRun):
        raise InputTypeError(f"run must be a ScheduledRun, got {type(run).__name__}")
    fig = mpl_figure.Figure(figsize=(8.0, 5.0), layout="constrained") if fig is None else fig
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    series = [("scheduled", run.response, "#1b9e77", "-")]
    if run.no_switch is not None:
        series.append(("starting design, no switch", run.no_switch, "#d95f02", "--"))
    if run.selected_only is not None:
        series.append(("selected design from the start", run.selected_only, "#7570b3", ":"))
    for label, res, color, style in series:
        ax1.plot(res.time, 1e3 * np.asarray(res.outputs["tip"]), style, color=color,
                 label=label, linewidth=1.0)
        ax2.plot(res.time, np.asarray(res.outputs["v_pa"]), style, color=color,
                 linewidth=1.0)
    for ax in (ax1, ax2):
        ax.axvline(run.switch_time, color="#999999", linewidth=0.8)
    est = run.estimate
    ax1.set_title(f"payload estimate {est['payload']:.3f} kg (used {est['payload_used']:.3f}, "
                  f"true {est['true_payload']:.3f}) -> design {run.selected}", fontsize=10)
    ax1.set_ylabel("tip deflection [mm]")
    ax1.legend(fontsize=8)
    ax2.set_ylabel("PZT voltage [V]")
    ax2.set_xlabel("time [s]")
    return fig
