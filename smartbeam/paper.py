"""The paper's case: the 60-degree, 2-second maneuver with and without PZT control.

:func:`paper_loop` designs every gain (LMIs for the fast loop and the observers,
the sliding surface for the slow loop) on the 3-mode design model and closes
the loop around a 10-mode validation plant; :func:`run_paper_case` simulates
the maneuver with and without the PZT loop and computes the metrics that the
command ``smartbeam paper`` writes to ``metrics.json``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .controllers import CompositeController, FastFeedback, SlidingModeController
from .design import design_all
from .model import FlexibleArm
from .observers import fast_observer, slow_observer
from .parameters import ArmParameters
from .simulate import CompositeLoop, Disturbances
from .split import split
from .trajectory import QuinticTrajectory

__all__ = [
    "PAPER_DESIGN",
    "PaperResult",
    "maneuver_metrics",
    "paper_loop",
    "response_metrics",
    "run_paper_case",
    "tip_settling_time",
]

#: Design requirements of the paper case (the paper tunes by hand and gives no
#: numbers; these are documented choices). Fast loop: decay rate 4 1/s (the
#: first flexible mode's vibration falls by e in 0.25 s, against 4.8 s open
#: loop) and damping ratio >= 0.1 within the 200 V limit for the initial set of
#: :func:`smartbeam.design.maneuver_initial_set` (the LMI design reports that a
#: damping of 0.15 would need 270 V); observers: decay rates above the loops
#: they serve; slow loop: 1 Hz tracking bandwidth, a disturbance bound of
#: 0.05 N m and 10 % inertia uncertainty. The fast observer is kept at 20 1/s
#: because spillover into the 10-mode plant's fourth mode (117 Hz), which the
#: 3-mode design model leaves out, grows with observer speed: the slowest pole
#: of the linearised loop (:meth:`CompositeLoop.linearized_poles`) is -3.6,
#: -3.3, -2.9 and -2.5 1/s for observer decay rates of 10, 20, 30 and 40 1/s.
PAPER_DESIGN = {
    "fast_decay_rate": 4.0,
    "fast_min_damping": 0.1,
    "slow_bandwidth": 2 * math.pi * 1.0,
    "disturbance_bound": 0.05,
    "inertia_uncertainty": 0.1,
    "slow_observer_decay": 40.0,
    "fast_observer_decay": 20.0,
}


def paper_loop(params: ArmParameters | None = None, *, design_modes=3, plant_modes=10,
               pzt=True, sample_rate=10_000.0, design=None, plant_params=None):
    """Design the composite controller and observers and close the loop.

    Parameters
    ----------
    params : ArmParameters, optional
        Design parameters (default :meth:`ArmParameters.paper`).
    design_modes : int, optional
        Modes of the design model (the paper's 3).
    plant_modes : int, optional
        Modes of the validation plant (default 10: spillover is in the loop).
    pzt : bool, optional
        False for the motor-only comparison (``v_pa = 0``).
    sample_rate : float, optional
        Controller and observer rate [Hz].
    design : smartbeam.design.DesignSet, optional
        Precomputed gains (default: :func:`smartbeam.design.design_all` with
        :data:`PAPER_DESIGN`).
    plant_params : ArmParameters, optional
        Parameters of the plant if they differ from the design ones
        (robustness studies).

    Returns
    -------
    CompositeLoop

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> loop = paper_loop()
    >>> loop.plant.n_modes, loop.model.n_modes, loop.sample_rate
    (10, 3, 10000.0)
    """
    params = ArmParameters.paper() if params is None else params
    model = split(FlexibleArm(params, design_modes))
    plant = FlexibleArm(params if plant_params is None else plant_params, plant_modes)
    if design is None:
        design = default_design(model)
    smc = design.sliding_mode
    slow = SlidingModeController(
        slope=smc.slope, switching_gain=smc.switching_gain, boundary_layer=smc.boundary_layer,
        inertia=model.slow_inertia, torque_limit=params.torque_limit,
    )
    fast = FastFeedback(np.ravel(design.fast_feedback.gain), model.quasi_steady_gain,
                        params.voltage_limit) if pzt else None
    return CompositeLoop(
        plant, model, CompositeController(slow, fast),
        slow_observer(model, np.ravel(design.slow_observer.gain)),
        fast_observer(model, np.ravel(design.fast_observer.gain)),
        sample_rate=sample_rate,
    )


def default_design(model, *, v_max=None, **requirements):
    """All gains of the paper case, from :data:`PAPER_DESIGN`.

    Parameters
    ----------
    model : TwoTimeScaleModel
    v_max : float, optional
        PZT voltage limit of the fast design [V] (default the arm's ``voltage_limit``).
    **requirements
        Overrides of :data:`PAPER_DESIGN` entries (same keys).

    Returns
    -------
    smartbeam.design.DesignSet
    """
    unknown = set(requirements) - set(PAPER_DESIGN)
    if unknown:
        raise ValueError(f"unknown design requirement(s) {sorted(unknown)}; allowed: "
                         f"{sorted(PAPER_DESIGN)}")
    d = {**PAPER_DESIGN, **requirements}
    return design_all(
        model, decay=d["fast_decay_rate"], damping=d["fast_min_damping"],
        v_max=model.arm.params.voltage_limit if v_max is None else v_max,
        bandwidth=d["slow_bandwidth"],
        disturbance_bound=d["disturbance_bound"],
        inertia_uncertainty=d["inertia_uncertainty"],
        slow_observer_decay=d["slow_observer_decay"],
        fast_observer_decay=d["fast_observer_decay"],
    )


def tip_settling_time(time, tip, t_f, threshold):
    """Time after ``t_f`` from which ``|tip|`` stays below ``threshold``.

    Returns 0 if it never exceeds the threshold after ``t_f`` and ``inf`` if it
    is still above it at the end of the record.
    """
    after = time >= t_f
    above = np.nonzero(np.abs(tip[after]) >= threshold)[0]
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == after.sum() - 1:
        return math.inf
    return float(time[after][last + 1] - t_f)


def _signals(response):
    return dict(zip(response.output_labels, response.outputs, strict=True))


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _decay_rate(time, tip, t_f):
    """Exponential decay rate [1/s] of the tip-vibration envelope after t_f.

    Least-squares line through log of the per-window peaks (windows of 0.25 s).
    """
    after = time >= t_f
    t, y = time[after], np.abs(tip[after])
    edges = np.arange(t[0], t[-1], 0.25)
    mids, peaks = [], []
    for a in edges[:-1]:
        window = (t >= a) & (t < a + 0.25)
        peak = y[window].max()
        if peak > 0:
            mids.append(a + 0.125)
            peaks.append(peak)
    if len(peaks) < 3:
        return math.nan
    slope = np.polyfit(mids, np.log(peaks), 1)[0]
    return float(-slope)


def response_metrics(response, t_f, *, settle_threshold=1e-3, fine_threshold=5e-5,
                     late_window=0.5):
    """Tracking, residual-vibration and effort metrics of one simulated maneuver.

    Needs only the outputs ``theta``, ``theta_d``, ``tip``, ``tau`` and
    ``v_pa``, so it serves every loop (composite or compensator). Thresholds
    and window as in :func:`maneuver_metrics`.

    Returns
    -------
    dict
        ``final_angle_error_deg``, ``max_tracking_error_deg``, the tip
        settling times, RMS and peaks, ``tip_decay_rate_per_s``,
        ``peak_torque_Nm`` and ``peak_voltage_V``.

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> response = paper_loop(plant_modes=4, sample_rate=2000.0).simulate(
    ...     QuinticTrajectory.paper(), 2.5)
    >>> bool(response_metrics(response, 2.0)["max_tracking_error_deg"] < 0.1)
    True
    """
    s = _signals(response)
    t = response.time
    after = t >= t_f
    tip = s["tip"]
    error = s["theta"] - s["theta_d"]
    return {
        "final_angle_error_deg": float(np.degrees(error[-1])),
        "max_tracking_error_deg": float(np.degrees(np.max(np.abs(error)))),
        "tip_settling_time_s": tip_settling_time(t, tip, t_f, settle_threshold),
        "tip_settling_time_fine_s": tip_settling_time(t, tip, t_f, fine_threshold),
        "tip_rms_after_tf_mm": 1e3 * _rms(tip[after]),
        "tip_rms_late_mm": 1e3 * _rms(tip[t >= t_f + late_window]),
        "tip_peak_final_window_mm": 1e3 * float(np.max(np.abs(tip[t >= t[-1] - late_window]))),
        "tip_peak_after_tf_mm": 1e3 * float(np.max(np.abs(tip[after]))),
        "tip_peak_mm": 1e3 * float(np.max(np.abs(tip))),
        "tip_decay_rate_per_s": _decay_rate(t, tip, t_f),
        "peak_torque_Nm": float(np.max(np.abs(s["tau"]))),
        "peak_voltage_V": float(np.max(np.abs(s["v_pa"]))),
    }


def maneuver_metrics(with_pzt, without_pzt, trajectory, *, settle_threshold=1e-3,
                     fine_threshold=5e-5, late_window=0.5):
    """The metrics of ``metrics.json`` from the two simulations.

    Parameters
    ----------
    with_pzt, without_pzt : control.TimeResponseData
        Results of :meth:`CompositeLoop.simulate` with and without the PZT loop.
    trajectory : QuinticTrajectory
    settle_threshold : float, optional
        Tip threshold of ``tip_settling_time_s`` [m] (default 1 mm).
    fine_threshold : float, optional
        Tip threshold of ``tip_settling_time_fine_s`` [m] (default 0.05 mm).
    late_window : float, optional
        ``tip_rms_late_mm`` is the RMS tip deflection from ``t_f + late_window`` on,
        ``tip_peak_final_window_mm`` the largest ``|tip|`` over the last ``late_window`` [s].

    Returns
    -------
    dict
        JSON-serialisable; angles in degrees where the key says ``_deg``.
    """
    t_f = trajectory.t_f
    out = {}
    for label, resp in (("with_pzt", with_pzt), ("without_pzt", without_pzt)):
        s = _signals(resp)
        out[label] = {
            **response_metrics(resp, t_f, settle_threshold=settle_threshold,
                               fine_threshold=fine_threshold, late_window=late_window),
            "slow_observer_rms_theta_rad": _rms(s["theta"] - s["theta_hat"]),
            "slow_observer_rms_theta_dot_rad_s": _rms(s["theta_dot"] - s["theta_dot_hat"]),
            "fast_observer_rms_z_f1": _rms(s["z_f1"] - s["z_f_hat1"]),
            "fast_observer_rms_eps_dz_f1": _rms(s["eps_dz_f1"] - s["eps_dz_f_hat1"]),
            "fast_observer_relative_rms_z_f1": _rms(s["z_f1"] - s["z_f_hat1"])
            / max(_rms(s["z_f1"]), 1e-300),
        }
    w = out["with_pzt"]
    summary = {key: w[key] for key in (
        "final_angle_error_deg", "max_tracking_error_deg", "peak_torque_Nm", "peak_voltage_V",
        "slow_observer_rms_theta_rad", "slow_observer_rms_theta_dot_rad_s",
        "fast_observer_rms_z_f1", "fast_observer_rms_eps_dz_f1")}
    for key in ("tip_settling_time_s", "tip_settling_time_fine_s", "tip_rms_after_tf_mm",
                "tip_rms_late_mm", "tip_peak_final_window_mm", "tip_peak_after_tf_mm",
                "tip_decay_rate_per_s"):
        summary[key] = {"with_pzt": w[key], "without_pzt": out["without_pzt"][key]}
    summary["thresholds_m"] = {"tip_settling_time_s": settle_threshold,
                               "tip_settling_time_fine_s": fine_threshold}
    summary["runs"] = out
    return summary


def _linear_summary(loop, first_mode):
    """Stability and first-flexible-mode decay of the loop linearised in its boundary layers."""
    poles = loop.linearized_poles()
    oscillatory = poles[poles.imag > 1.0]
    nearest = oscillatory[np.argmin(np.abs(np.abs(oscillatory) - first_mode))]
    return {
        "max_real_part_per_s": float(np.max(poles.real)),
        "first_mode_pole": [float(nearest.real), float(nearest.imag)],
        "first_mode_decay_per_s": float(-nearest.real),
        "first_mode_damping": float(-nearest.real / abs(nearest)),
    }


@dataclass
class PaperResult:
    """Simulations and metrics of the paper's case."""

    with_pzt: object
    without_pzt: object
    metrics: dict
    trajectory: QuinticTrajectory
    loop: CompositeLoop
    settings: dict = field(default_factory=dict)


def run_paper_case(params=None, *, theta_f_deg=60.0, t_f=2.0, t_end=5.0, sample_rate=10_000.0,
                   design_modes=3, plant_modes=10, disturbances=None, seed=0):
    """Run the paper's maneuver with and without the PZT loop.

    Parameters
    ----------
    params : ArmParameters, optional
        Default :meth:`ArmParameters.paper`.
    theta_f_deg : float, optional
        Maneuver angle [degrees] (the paper's 60).
    t_f : float, optional
        Maneuver time [s] (the paper's 2).
    t_end : float, optional
        Simulated time [s].
    sample_rate : float, optional
        Controller rate [Hz].
    design_modes, plant_modes : int, optional
        Modes of the design model and of the validation plant.
    disturbances : Disturbances, optional
        Noise, quantisation and disturbance (default none); its seed is
        replaced by ``seed``.
    seed : int, optional
        Seed of all random signals.

    Returns
    -------
    PaperResult

    Examples
    --------
    >>> from smartbeam import run_paper_case
    >>> result = run_paper_case(t_end=2.5)
    >>> bool(result.metrics["max_tracking_error_deg"] < 0.1)
    True
    """
    params = ArmParameters.paper() if params is None else params
    trajectory = QuinticTrajectory.from_degrees(0.0, theta_f_deg, t_f)
    dist = Disturbances() if disturbances is None else disturbances
    dist = dataclasses.replace(dist, seed=seed)
    loop = paper_loop(params, design_modes=design_modes, plant_modes=plant_modes,
                      sample_rate=sample_rate)
    motor_only = CompositeLoop(
        loop.plant, loop.model, CompositeController(loop.controller.slow, None),
        loop.slow_observer, loop.fast_observer, sample_rate=sample_rate,
    )
    with_pzt = loop.simulate(trajectory, t_end, disturbances=dist)
    without_pzt = motor_only.simulate(trajectory, t_end, disturbances=dist)
    metrics = maneuver_metrics(with_pzt, without_pzt, trajectory)
    first_mode = 2 * math.pi * float(loop.plant.natural_frequencies()[0])
    metrics["linearized"] = {
        label: _linear_summary(lp, first_mode)
        for label, lp in (("with_pzt", loop), ("without_pzt", motor_only))
    }
    settings = {"theta_f_deg": theta_f_deg, "t_f": t_f, "t_end": t_end,
                "sample_rate_Hz": sample_rate, "design_modes": design_modes,
                "plant_modes": plant_modes, "seed": seed, "disturbances": dist.__dict__}
    metrics["settings"] = settings
    return PaperResult(with_pzt, without_pzt, metrics, trajectory, loop, settings)
