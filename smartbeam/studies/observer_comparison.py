"""The slow observers compared on one loop: linear + boundary layer against super-twisting.

:func:`compare_observers` runs a loop with each slow observer over the same maneuver in a
few cases (the nominal plant, a payload the design does not know, a constant hub
disturbance, a quantised encoder) and returns the numbers: the rate-estimation error, the
tip vibration and the chattering of the commands. :func:`observer_timing_margins` measures
the effect of the timing options on the loop's slowest linearised pole. The figure is
:func:`smartbeam.studies.plot_observer_comparison`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .. import _validate
from ..loop.base import SampledLoop
from ..loop.disturbances import Disturbances
from ..loop.layout import COMPUTATION_DELAYS, OBSERVER_FORMS
from ..loop.observers import super_twisting_observer
from ..model.arm import FlexibleArm
from ..trajectory import QuinticTrajectory

__all__ = [
    "OBSERVER_CASES",
    "ObserverComparison",
    "compare_observers",
    "observer_timing_margins",
    "total_variation",
]

#: The cases of :func:`compare_observers`: what each changes against the nominal run.
OBSERVER_CASES = {
    "nominal": "the design's plant, no disturbance",
    "payload": "a tip mass the design does not know (``payload`` kg)",
    "disturbance": "a constant hub torque (``disturbance`` N m) from t_f + 0.5 s",
    "quantisation": "a quantised encoder (``encoder_lines`` lines, x4 quadrature)",
}


def total_variation(signal):
    """``sum |x[k+1] - x[k]|`` of a sampled signal: its chattering (same units).

    Parameters
    ----------
    signal : array_like
        The sampled signal.

    Examples
    --------
    >>> total_variation([0.0, 1.0, -1.0, -1.0])
    3.0
    """
    x = np.asarray(signal, dtype=float)
    return float(np.sum(np.abs(np.diff(x))))


@dataclass
class ObserverComparison:
    """The numbers of :func:`compare_observers`.

    Attributes
    ----------
    metrics : dict
        ``metrics[case][observer]``: a dict of ``rate_error_rms`` and ``rate_error_max``
        [rad/s] (``theta_dot - theta_dot_hat`` over the whole run), ``rate_error_late``
        [rad/s] (max over the last second), ``tip_peak_after_tf_mm``,
        ``tip_rms_after_tf_mm``, ``v_pa_total_variation_after_tf`` [V] and
        ``tau_total_variation_after_tf`` [N m] (:func:`total_variation` after t_f).
    traces : dict
        ``traces[case][observer]``: decimated ``time``, ``rate_error``, ``tip``, ``v_pa``.
    acceleration_bound : float
        L [rad/s^2] of the super-twisting observer.
    gains : tuple of float
        Its ``(k1, k2)``.
    t_f : float
        End of the maneuver [s].
    settings : dict
        ``payload``, ``disturbance``, ``encoder_lines``, ``t_end``.
    """

    metrics: dict
    traces: dict
    acceleration_bound: float
    gains: tuple
    t_f: float
    settings: dict = field(default_factory=dict)

    def table(self, name):
        """``{case: {observer: value}}`` of one metric."""
        return {case: {obs: row[name] for obs, row in per.items()}
                for case, per in self.metrics.items()}


def _run_metrics(resp, t_f, t_end):
    out = resp.outputs
    t = resp.time
    after = t > t_f
    late = t > t_end - 1.0
    err = np.asarray(out["theta_dot"]) - np.asarray(out["theta_dot_hat"])
    tip = np.asarray(out["tip"])
    return {
        "rate_error_rms": float(np.sqrt(np.mean(err ** 2))),
        "rate_error_max": float(np.max(np.abs(err))),
        "rate_error_late": float(np.max(np.abs(err[late]))),
        "tip_peak_after_tf_mm": 1e3 * float(np.max(np.abs(tip[after]))),
        "tip_rms_after_tf_mm": 1e3 * float(np.sqrt(np.mean(tip[after] ** 2))),
        "v_pa_total_variation_after_tf": total_variation(np.asarray(out["v_pa"])[after]),
        "tau_total_variation_after_tf": total_variation(np.asarray(out["tau"])[after]),
    }


def compare_observers(loop, trajectory=None, *, t_end=None, payload=0.05, disturbance=0.05,
                      encoder_lines=4096, acceleration_bound=None, cases=None, decimate=10):
    """Each slow observer on the same loop, maneuver and cases.

    Parameters
    ----------
    loop : SampledLoop
        The loop with its default (linear) slow observer, e.g.
        :func:`smartbeam.paper_loop`.
    trajectory : QuinticTrajectory, optional
        Default :meth:`QuinticTrajectory.paper`.
    t_end : float, optional
        Run length [s] (default ``t_f + 3``).
    payload : float, optional
        Tip mass of the ``'payload'`` case [kg] (default 0.05).
    disturbance : float, optional
        Hub torque of the ``'disturbance'`` case [N m] (default 0.05).
    encoder_lines : int, optional
        Lines of the encoder of the ``'quantisation'`` case (resolution
        ``2 pi / (4 lines)``).
    acceleration_bound : float, optional
        L of the super-twisting observer [rad/s^2] (default: from the loop's sliding-mode
        design, :func:`~smartbeam.loop.super_twisting_observer`).
    cases : sequence of str, optional
        A subset of :data:`OBSERVER_CASES` (default all).
    decimate : int, optional
        Keep every ``decimate``-th sample in the traces.

    Returns
    -------
    ObserverComparison
    """
    _validate.instance("loop", loop, SampledLoop, "a smartbeam loop (a SampledLoop)")
    if loop.slow_observer_kind != "linear":
        raise ValueError("loop must have the linear slow observer (it is compared with the "
                         "super-twisting one built here)")
    trajectory = QuinticTrajectory.paper() if trajectory is None else trajectory
    _validate.instance("trajectory", trajectory, QuinticTrajectory)
    t_end = trajectory.t_f + 3.0 if t_end is None else _validate.real(
        "t_end", t_end, low=0, low_open=True, unit="[s]")
    cases = tuple(OBSERVER_CASES) if cases is None else tuple(cases)
    for case in cases:
        if case not in OBSERVER_CASES:
            raise ValueError(f"cases may only name {tuple(OBSERVER_CASES)}, got {case!r}")
    payload = _validate.nonnegative("payload", payload)
    disturbance = _validate.nonnegative("disturbance", disturbance)
    encoder_lines = _validate.integer("encoder_lines", encoder_lines, low=1)
    decimate = _validate.integer("decimate", decimate, low=1)
    sto = super_twisting_observer(loop.model, acceleration_bound,
                                  sliding_mode=loop.slow_law)
    observers = {"linear": loop.slow_observer, "super_twisting": sto}
    heavy = FlexibleArm(dataclasses.replace(loop.plant.params, tip_mass=float(payload)),
                        loop.plant.n_modes, correction=loop.plant.correction)
    setups = {
        "nominal": (loop.plant, Disturbances()),
        "payload": (heavy, Disturbances()),
        "disturbance": (loop.plant, Disturbances(torque=float(disturbance),
                                                 torque_start=trajectory.t_f + 0.5)),
        "quantisation": (loop.plant, Disturbances(
            encoder_resolution=2 * math.pi / (4 * encoder_lines))),
    }
    metrics, traces = {}, {}
    for case in cases:
        plant, dist = setups[case]
        metrics[case], traces[case] = {}, {}
        for name, observer in observers.items():
            run = loop.replace(plant=plant, slow_observer=observer)
            resp = run.simulate(trajectory, t_end, disturbances=dist)
            metrics[case][name] = _run_metrics(resp, trajectory.t_f, t_end)
            out = resp.outputs
            sel = slice(None, None, decimate)
            traces[case][name] = {
                "time": resp.time[sel],
                "rate_error": (np.asarray(out["theta_dot"])
                               - np.asarray(out["theta_dot_hat"]))[sel],
                "tip": np.asarray(out["tip"])[sel], "v_pa": np.asarray(out["v_pa"])[sel],
            }
    return ObserverComparison(
        metrics=metrics, traces=traces, acceleration_bound=sto.acceleration_bound,
        gains=(sto.k1, sto.k2), t_f=trajectory.t_f,
        settings={"payload": payload, "disturbance": disturbance,
                  "encoder_lines": encoder_lines, "t_end": t_end})


def observer_timing_margins(loop, *, near=None):
    """The loop's slowest linearised pole for each timing option.

    Parameters
    ----------
    loop : SampledLoop
        With the linear slow observer (the linearisation refuses the super-twisting one).
    near : float, optional
        Also report the pole closest to this frequency [Hz] (e.g. 117 Hz, the paper
        plant's fourth mode): its damping ratio.

    Returns
    -------
    dict
        ``{(delay_samples, observer_form): {"slowest_pole": complex [1/s],
        "slowest_decay": float [1/s], "near_pole": complex, "near_damping": float}}``
        for the four combinations (``near_*`` only with ``near``).
    """
    out = {}
    for delay in COMPUTATION_DELAYS:
        for form in OBSERVER_FORMS:
            poles = loop.replace(delay_samples=delay, observer_form=form) \
                .linearized_poles()
            slowest = poles[np.argmax(poles.real)]
            row = {"slowest_pole": complex(slowest), "slowest_decay": float(-slowest.real)}
            if near is not None:
                upper = poles[poles.imag >= 0]
                p = upper[np.argmin(np.abs(np.abs(upper) - 2 * math.pi * float(near)))]
                row["near_pole"] = complex(p)
                row["near_damping"] = float(-p.real / abs(p))
            out[(delay, form)] = row
    return out
