"""Alternative fast-loop (PZT) controllers, compared on the paper's maneuver and plant.

The slow loop stays the paper's sliding-mode law with its sliding-mode
observer; only the vibration controller on the PZT changes:

``none``
    No PZT control (``v_pa = 0``).
``pd``
    The paper's PD on the fast state ``[z_f, eps dz_f/dt]`` estimated by the
    fast sliding-mode observer (:class:`~smartbeam.loop.composite.CompositeLoop`
    with the LMI gains of the paper case's requirements,
    :meth:`smartbeam.DesignRequirements.paper`).
``lqr``
    The same observer-based structure with an LQR gain on the fast model
    (:func:`control.lqr`; state weight: the mechanical energy of the fast
    modes; the input weight is set so that the first mode decays as fast as
    with the PD design -- equal performance, compare the rest).
``ppf``
    Positive position feedback on the sensor voltage: a second-order filter
    tuned to the first flexible mode, ``xi'' + 2 zeta_f w_f xi' + w_f^2 xi =
    w_f^2 v_ps``, ``v_pa = s g xi`` (``s`` the sign of the static gain
    v_pa -> v_ps, so the loop is positive feedback).
``srf``
    Strain-rate feedback: ``v_pa = -s g d(v_ps)/dt`` through a second-order
    roll-off at ``w_c`` (default ten times the first mode).

PPF and SRF are output-feedback dynamic compensators: :class:`CompensatorLoop`
runs them (discretised exactly at the loop rate, zero-order hold on the
measured ``v_ps``) around the same plant discretisation and slow loop as
:class:`~smartbeam.loop.composite.CompositeLoop`. Their gains (and the PPF filter's
frequency and damping) are tuned on the design model's fast subsystem for the
largest damping of the poles near the first mode.

:func:`compare_controllers` runs all five on the nominal plant and on plants
with a perturbed beam modulus (the controllers stay tuned to the nominal
model) and tabulates residual settling, RMS tip after ``t_f``, peak voltage and
the linearised closed loop's stability and first-mode damping.

Settling bands
    The residual vibration of this maneuver stays far below the paper's 1 mm band
    (``tip_settling_time_s`` of :func:`smartbeam.loop.metrics.response_metrics`), so
    the comparison reports settling into narrower bands, under names that say the
    band: ``tip_settling_time_50um_s`` and ``tip_settling_time_10um_s`` by default
    (:func:`settling_time_key`).

Files
    :func:`write_comparison` writes ``comparison.json`` with :mod:`smartbeam._json`
    and the format header :data:`COMPARISON_FORMAT`; :func:`read_comparison`
    reads it back (and refuses another format or version, naming the file).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .. import _files, _json, _validate
from .._compat import trajectory_keyword
from .._lazy import mpl_figure
from ..design import DesignRequirements, design_all
from ..design.compensators import (
    first_mode_summary,
    lqr_fast_feedback,
    ppf_compensator,
    srf_compensator,
    tune_ppf,
    tune_srf,
)
from ..exceptions import InputTypeError, SimulationDivergedError
from ..gains import CompositeController, FastFeedbackDesign
from ..loop.compensator import CompensatorLoop
from ..loop.composite import CompositeLoop
from ..loop.factory import build_loop
from ..loop.layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE
from ..loop.metrics import metric_label, response_metrics
from ..model.arm import FlexibleArm
from ..model.parameters import ArmParameters
from ..model.timescale import split
from ..trajectory import QuinticTrajectory

__all__ = [
    "COMPARISON_FORMAT",
    "CONTROLLERS",
    "CONTROLLER_LABELS",
    "ComparisonResult",
    "compare_controllers",
    "comparison_table",
    "controller_loops",
    "plot_comparison",
    "plot_sensitivity",
    "read_comparison",
    "settling_time_key",
    "tune_alternatives",
    "unstable_controllers",
    "write_comparison",
]

#: Names of the compared fast-loop controllers, in table order.
CONTROLLERS = ("none", "pd", "lqr", "ppf", "srf")

#: The ``format`` header of ``comparison.json`` (version 1 was the unversioned file of
#: the previous release, whose ``tip_settling_time_s`` meant the 0.05 mm band).
COMPARISON_FORMAT = {"name": "smartbeam-comparison", "version": 2}

#: Default settling bands of :func:`compare_controllers` [m]: 0.05 mm and 0.01 mm.
_DEFAULT_BANDS = (5e-5, 1e-5)


# ------------------------------------------------------------------- the comparison
def _backed_off(tuning, nominal, make, *, factor=0.8, max_steps=60):
    """Scale a tuned gain down until the linearised loop on the nominal validation plant is
    stable with no mode below half the plant's smallest modal damping ratio (spillover check)."""
    floor = 0.5 * float(nominal.plant.damping_ratios().min())
    w1 = 2 * math.pi * float(nominal.plant.natural_frequencies()[0])
    gain = tuning["gain"]
    for step in range(max_steps + 1):
        comp = make(gain)
        loop = CompensatorLoop(nominal.plant, nominal.model, nominal.controller.slow,
                               nominal.slow_observer, comp,
                               voltage_limit=nominal.plant.params.voltage_limit,
                               sample_rate=nominal.sample_rate)
        summary = first_mode_summary(loop.linearized_poles(), w1)
        if summary["max_real_part_per_s"] < 0 and summary["min_damping"] >= floor:
            out = dict(tuning, gain=gain, compensator=comp, design_gain=tuning["gain"],
                       back_off=gain / tuning["gain"], back_off_steps=step,
                       validation_first_mode_damping=summary["first_mode_damping"])
            return out
        gain *= factor
    raise ValueError("no gain of the tuned compensator keeps the validation plant stable; "
                     "retune it (lower roll-off, other filter)")


def tune_alternatives(nominal, *, controllers=("ppf", "srf", "lqr")):
    """Tune PPF, SRF and LQR for a nominal paper loop.

    PPF and SRF are tuned on the design model (:func:`tune_ppf`, :func:`tune_srf`)
    and then backed off (gain times 0.8 per step) until the linearised loop on the
    nominal validation plant -- the modes the design model leaves out included --
    is stable with every mode keeping at least half the plant's modal damping: the
    same spillover check that set the paper design's fast-observer decay. LQR
    matches the PD design's first-mode decay (:func:`lqr_fast_feedback`).

    Parameters
    ----------
    nominal : CompositeLoop
        The paper loop on the nominal plant (:func:`smartbeam.report.paper.paper_loop`).
    controllers : sequence of {'ppf', 'srf', 'lqr'}, optional

    Returns
    -------
    dict
        Name -> tuning dict (with ``compensator`` for PPF and SRF, ``gain``, the
        design-model ``damping``, ``back_off`` and ``validation_first_mode_damping``).

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> tun = tune_alternatives(paper_loop(plant_modes=4, sample_rate=2000.0),
    ...                         controllers=("srf",))
    >>> 0 < tun["srf"]["back_off"] <= 1
    True
    """
    model = nominal.model
    out = {}
    for name in controllers:
        if name == "ppf":
            t = tune_ppf(model)
            out[name] = _backed_off(t, nominal, lambda g, t=t: ppf_compensator(
                t["omega_f"], t["zeta_f"], g, sign=t["sign"]))
        elif name == "srf":
            t = tune_srf(model)
            out[name] = _backed_off(t, nominal, lambda g, t=t: srf_compensator(
                g, t["omega_c"], order=t["order"], sign=t["sign"]))
        elif name == "lqr":
            if nominal.controller.fast is None:
                raise ValueError("nominal must have the PD law (pzt=True) for the LQR match")
            out[name] = lqr_fast_feedback(model, reference_gain=nominal.controller.fast.gain)
        else:
            raise ValueError(f"controllers may only name 'ppf', 'srf', 'lqr', got {name!r}")
    return out


def controller_loops(params=None, *, plant_params=None, design_modes=3,
                     plant_modes=DEFAULT_PLANT_MODES,
                     sample_rate=DEFAULT_SAMPLE_RATE, design=None, tunings=None,
                     controllers=CONTROLLERS):
    """The five closed loops on one plant (controllers tuned on the nominal design model).

    Parameters
    ----------
    params : ArmParameters, optional
        Design (nominal) parameters (default :meth:`ArmParameters.paper`).
    plant_params : ArmParameters, optional
        Parameters of the simulated plant (default ``params``).
    design_modes, plant_modes, sample_rate : optional
        As in :func:`smartbeam.report.paper.paper_loop`.
    design : DesignSet, optional
        Gains of the paper's design (default
        ``design_all(model, DesignRequirements.paper())``).
    tunings : dict, optional
        Result of a previous call's ``tunings`` (skips the PPF/SRF/LQR tuning).
    controllers : sequence of str, optional
        Subset of :data:`CONTROLLERS`.

    Returns
    -------
    loops : dict
        Name -> :class:`CompositeLoop` (none, pd, lqr) or :class:`CompensatorLoop`.
    tunings : dict
        ``ppf``, ``srf``, ``lqr`` tuning results (see :func:`tune_ppf` etc.).

    Examples
    --------
    >>> loops, tun = controller_loops(plant_modes=4, sample_rate=2000.0,
    ...                               controllers=("none", "ppf"))
    >>> sorted(loops), type(loops["ppf"]).__name__
    (['none', 'ppf'], 'CompensatorLoop')
    """
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"controllers may only name {CONTROLLERS}, got {c!r}")
    params = ArmParameters.paper() if params is None else params
    model = split(FlexibleArm(params, design_modes))
    design = design_all(model, DesignRequirements.paper()) if design is None else design
    base = build_loop(design, params, plant_modes=plant_modes, sample_rate=sample_rate,
                      plant_params=plant_params)
    tunings = dict(tunings or {})
    missing = [c for c in ("ppf", "srf", "lqr") if c in controllers and c not in tunings]
    if missing:
        nominal = base if plant_params is None else build_loop(
            design, params, plant_modes=plant_modes, sample_rate=sample_rate)
        tunings.update(tune_alternatives(nominal, controllers=missing))
    slow = base.controller.slow
    loops = {}
    for name in controllers:
        if name == "pd":
            loops[name] = base
        elif name == "none":
            loops[name] = CompositeLoop(base.plant, base.model, CompositeController(slow, None),
                                        base.slow_observer, base.fast_observer,
                                        sample_rate=sample_rate)
        elif name == "lqr":
            law = FastFeedbackDesign(tunings["lqr"]["gain"], base.model.quasi_steady_gain,
                               params.voltage_limit)
            loops[name] = CompositeLoop(base.plant, base.model, CompositeController(slow, law),
                                        base.slow_observer, base.fast_observer,
                                        sample_rate=sample_rate)
        else:
            loops[name] = CompensatorLoop(base.plant, base.model, slow, base.slow_observer,
                                          tunings[name]["compensator"],
                                          voltage_limit=params.voltage_limit,
                                          sample_rate=sample_rate)
    return loops, tunings


def settling_time_key(threshold):
    """Row key of the tip settling time into the band ``|tip| < threshold`` [m].

    The band is in micrometres in the name, so that one name has one meaning (the
    paper's ``tip_settling_time_s`` is the 1 mm band).

    Parameters
    ----------
    threshold : float
        Band half-width [m].

    Examples
    --------
    >>> settling_time_key(5e-5), settling_time_key(1e-5), settling_time_key(2.5e-6)
    ('tip_settling_time_50um_s', 'tip_settling_time_10um_s', 'tip_settling_time_2p5um_s')
    """
    try:
        value = float(threshold)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"threshold must be a finite number > 0 [m], got {threshold!r}")
    micrometres = f"{round(value * 1e6, 6):g}".replace(".", "p")
    return f"tip_settling_time_{micrometres}um_s"


#: The threshold-free response metrics a comparison row carries (see
#: :func:`smartbeam.loop.metrics.response_metrics`); the settling times come in addition.
_ROW_METRICS = ("tip_settling_time_2pct_s", "tip_settling_time_05pct_s",
                "tip_rms_after_tf_mm", "tip_peak_after_tf_mm", "peak_voltage_V",
                "max_tracking_error_deg")


def _row_metric_names(bands):
    return (*(settling_time_key(b) for b in bands), *_ROW_METRICS)


def _response_metrics(resp, t_f, bands):
    """The row's metrics: one call of response_metrics, its two settling times renamed
    by their bands."""
    settle, fine = bands
    metrics = response_metrics(resp, t_f, settle_threshold=settle, fine_threshold=fine)
    return {settling_time_key(settle): metrics["tip_settling_time_s"],
            settling_time_key(fine): metrics["tip_settling_time_fine_s"],
            **{key: metrics[key] for key in _ROW_METRICS}}


@dataclass
class ComparisonResult:
    """Rows of the controller comparison and the nominal responses.

    Attributes
    ----------
    rows : list of dict
        One per (controller, modulus factor): ``controller``, ``modulus_factor``,
        the response metrics (the settling times into the two bands of the
        comparison, by default ``tip_settling_time_50um_s`` and
        ``tip_settling_time_10um_s`` -- see :func:`settling_time_key` --, the
        settling times relative to the maneuver's peak, ``tip_settling_time_2pct_s``
        and ``tip_settling_time_05pct_s``, ``tip_rms_after_tf_mm``,
        ``tip_peak_after_tf_mm``, ``peak_voltage_V``, ``max_tracking_error_deg``; NaN if
        the run diverged, with ``diverged`` True) and the linearised loop's
        ``max_real_part_per_s``, ``min_damping``, ``first_mode_damping``,
        ``first_mode_decay_per_s``.
    responses : dict
        Controller -> TimeResponseData on the nominal plant.
    tunings : dict
        Tuning results of PPF, SRF and LQR.
    settings : dict

    Examples
    --------
    >>> res = ComparisonResult([{"controller": "pd", "modulus_factor": 1.0,
    ...                          "peak_voltage_V": 26.6}])
    >>> res.row("pd")["peak_voltage_V"]
    26.6
    """

    rows: list
    responses: dict = field(default_factory=dict)
    tunings: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)

    def row(self, controller, modulus_factor=1.0):
        """The row of ``controller`` at ``modulus_factor``."""
        for r in self.rows:
            if r["controller"] == controller and math.isclose(r["modulus_factor"],
                                                               modulus_factor):
                return r
        raise ValueError(f"no row for controller={controller!r}, "
                         f"modulus_factor={modulus_factor!r}")

    def to_dict(self):
        """The ``comparison.json`` document: rows, tunings (without the compensator
        objects) and settings, encoded by :mod:`smartbeam._json` (strict JSON, NaN as
        ``"nan"``), with the :data:`COMPARISON_FORMAT` header."""
        tun = {k: {kk: vv for kk, vv in v.items() if kk != "compensator"}
               for k, v in self.tunings.items()}
        return _json.encode({"format": COMPARISON_FORMAT, "rows": self.rows,
                             "tunings": tun, "settings": self.settings})

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict` (no responses; arrays of the tunings as lists).

        Raises :class:`~smartbeam.exceptions.FileFormatError`, naming ``source``, for a
        document of another format or version.
        """
        _json.check_format(data, COMPARISON_FORMAT["name"], {COMPARISON_FORMAT["version"]},
                           source=source)
        data = _json.decode(data)
        return cls(rows=data["rows"], tunings=data.get("tunings", {}),
                   settings=data.get("settings", {}))

    @classmethod
    def load(cls, path):
        """Deprecated name of :func:`read_comparison`."""
        warnings.warn("ComparisonResult.load is deprecated, use "
                      "smartbeam.studies.read_comparison", FutureWarning, stacklevel=2)
        return read_comparison(path)


def read_comparison(path):
    """Read ``comparison.json``: a folder written by :func:`write_comparison`, or the file
    itself.

    Parameters
    ----------
    path : str or os.PathLike
        The folder or the file.

    Returns
    -------
    ComparisonResult

    Examples
    --------
    >>> import tempfile
    >>> rows = [{"controller": "pd", "modulus_factor": 1.0, "tip_rms_after_tf_mm": 0.02,
    ...          "tip_settling_time_50um_s": float("inf")}]
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     back = read_comparison(write_comparison(ComparisonResult(rows), tmp)["json"])
    >>> back.rows == rows
    True
    """
    path = Path(path)
    if path.is_dir():
        path = path / "comparison.json"
    return ComparisonResult.from_dict(_json.read(path), source=str(path))


@trajectory_keyword
def compare_controllers(params=None, *, modulus_factors=(0.8, 1.0, 1.2), controllers=CONTROLLERS,
                        design_modes=3, plant_modes=DEFAULT_PLANT_MODES,
                        sample_rate=DEFAULT_SAMPLE_RATE, theta_f_deg=60.0,
                        t_f=2.0, t_end=5.0, disturbances=None,
                        settle_threshold=_DEFAULT_BANDS[0], fine_threshold=_DEFAULT_BANDS[1],
                        design=None):
    """Run every fast-loop controller on the maneuver, nominal and with a perturbed modulus.

    The controllers are designed/tuned on the nominal parameters; the plant's
    beam modulus is scaled by each of ``modulus_factors``.

    Parameters
    ----------
    params : ArmParameters, optional
        Nominal parameters (default the paper's).
    modulus_factors : sequence of float, optional
        Plant beam modulus / nominal (default 0.8, 1, 1.2: the +-20 % study).
    controllers : sequence of str, optional
        Subset of :data:`CONTROLLERS`.
    design_modes, plant_modes, sample_rate, t_end : optional
        As for the paper case.
    trajectory : QuinticTrajectory, optional
        The maneuver, flown as its amplitude from 0 (default the paper's, 60 degrees in
        2 s: :meth:`QuinticTrajectory.paper`); ``theta_f_deg`` and ``t_f`` are its
        deprecated form.
    disturbances : Disturbances, optional
    settle_threshold, fine_threshold : float, optional
        Tip bands of the two settling times [m] (default 0.05 and 0.01 mm: the
        residual vibration of this maneuver stays below the paper's 1 mm). The rows
        name them by the band: ``settling_time_key(settle_threshold)``, by default
        ``tip_settling_time_50um_s``, and ``tip_settling_time_10um_s``.
    design : DesignSet, optional
        The paper design's gains (e.g. ``DesignSet.from_file("gains.json")``; its own
        mode count replaces ``design_modes``, and its arm is the default ``params``);
        default the paper case's design
        (``design_all(model, DesignRequirements.paper())``) on ``design_modes`` modes.

    Returns
    -------
    ComparisonResult

    Examples
    --------
    >>> res = compare_controllers(modulus_factors=(1.0,), controllers=("none", "srf"),
    ...                           plant_modes=4, sample_rate=2000.0, t_end=3.0)
    >>> r = res.row("srf")
    >>> bool(r["tip_rms_after_tf_mm"] < res.row("none")["tip_rms_after_tf_mm"])
    True
    """
    if params is None:
        params = getattr(design, "params", None) or ArmParameters.paper()
    bands = (settle_threshold, fine_threshold)
    keys = [settling_time_key(b) for b in bands]  # checks the bands
    if keys[0] == keys[1]:
        raise ValueError(f"settle_threshold and fine_threshold must be different bands, got "
                         f"{settle_threshold!r} and {fine_threshold!r}")
    if isinstance(modulus_factors, (str, bytes)) or not hasattr(modulus_factors, "__len__"):
        raise InputTypeError(f"modulus_factors must be a list of numbers > 0, got "
                             f"{modulus_factors!r}")
    factors = [_validate.real(f"modulus_factors[{i}]", f, low=0, low_open=True)
               for i, f in enumerate(modulus_factors)]
    if not factors:
        raise ValueError("modulus_factors must hold at least one number > 0")
    traj = QuinticTrajectory.from_degrees(0.0, theta_f_deg, t_f)
    if design is None:
        design = design_all(split(FlexibleArm(params, design_modes)), DesignRequirements.paper())
    design_modes = int(design.fast_feedback.n_modes)
    tunings = None
    rows, responses = [], {}
    for factor in factors:
        plant_params = dataclasses.replace(params, beam=dataclasses.replace(
            params.beam, youngs_modulus=params.beam.youngs_modulus * factor))
        loops, tunings = controller_loops(params, plant_params=plant_params,
                                          design_modes=design_modes, plant_modes=plant_modes,
                                          sample_rate=sample_rate, design=design,
                                          tunings=tunings, controllers=controllers)
        w1 = 2 * math.pi * float(loops[controllers[0]].plant.natural_frequencies()[0])
        for name in controllers:
            loop = loops[name]
            row = {"controller": name, "modulus_factor": factor}
            try:
                resp = loop.simulate(traj, t_end, disturbances=disturbances)
                row.update(_response_metrics(resp, t_f, bands))
                row["diverged"] = False
                if math.isclose(factor, 1.0):
                    responses[name] = resp
            except SimulationDivergedError:
                row.update(dict.fromkeys(_row_metric_names(bands), math.nan))
                row["diverged"] = True
            lin = first_mode_summary(loop.linearized_poles(), w1)
            row.update(max_real_part_per_s=lin["max_real_part_per_s"],
                       min_damping=lin["min_damping"],
                       first_mode_damping=lin["first_mode_damping"],
                       first_mode_decay_per_s=lin["first_mode_decay_per_s"])
            rows.append(row)
    settings = {"modulus_factors": factors, "controllers": list(controllers),
                "design_modes": design_modes, "plant_modes": plant_modes,
                "sample_rate_Hz": sample_rate, "theta_f_deg": theta_f_deg, "t_f": t_f,
                "t_end": t_end, "settle_threshold_m": settle_threshold,
                "fine_threshold_m": fine_threshold}
    return ComparisonResult(rows=rows, responses=responses, tunings=tunings or {},
                            settings=settings)


def _table_columns(settings):
    """(key, heading, format) of the table; the settling bands from the settings."""
    bands = (settings.get("settle_threshold_m", _DEFAULT_BANDS[0]),
             settings.get("fine_threshold_m", _DEFAULT_BANDS[1]))
    return (
        ("controller", "controller", "{}"),
        ("modulus_factor", "E/E0", "{:.2f}"),
        *((settling_time_key(b), f"settle {1e3 * b:g} mm [s]", "{:.3f}") for b in bands),
        ("tip_settling_time_05pct_s", "settle 0.5 % of peak [s]", "{:.3f}"),
        ("tip_rms_after_tf_mm", "RMS tip after t_f [mm]", "{:.4f}"),
        ("peak_voltage_V", "peak |v_pa| [V]", "{:.1f}"),
        ("max_real_part_per_s", "max Re(pole) [1/s]", "{:.3f}"),
        ("first_mode_damping", "mode-1 damping", "{:.4f}"),
        ("min_damping", "min damping", "{:.4f}"),
        ("stable", "stable", "{}"),
    )


def unstable_controllers(result):
    """The controllers whose linearised loop is unstable on at least one of the
    comparison's plants: ``{name: [modulus factors]}`` (max Re(pole) >= 0).

    Parameters
    ----------
    result : ComparisonResult
        What :func:`compare_controllers` returns.

    Examples
    --------
    >>> rows = [{"controller": "lqr", "modulus_factor": 0.8, "max_real_part_per_s": 4.8},
    ...         {"controller": "lqr", "modulus_factor": 1.0, "max_real_part_per_s": -0.3},
    ...         {"controller": "pd", "modulus_factor": 1.0, "max_real_part_per_s": -2.0}]
    >>> unstable_controllers(ComparisonResult(rows))
    {'lqr': [0.8]}
    """
    out = {}
    for r in result.rows:
        value = r.get("max_real_part_per_s", math.nan)
        if not (value < 0):  # NaN (not linearised) counts as not shown stable
            out.setdefault(r["controller"], []).append(r["modulus_factor"])
    return out


def _table_notes(result):
    """What the table's marks mean: the unstable controllers and the n/a cells."""
    notes = []
    unstable = unstable_controllers(result)
    if unstable:
        which = "; ".join(f"{name} (E/E0 " + ", ".join(f"{f:g}" for f in factors) + ")"
                          for name, factors in unstable.items())
        notes.append(f"UNSTABLE on some plant (max Re(pole) >= 0; its metrics there are a "
                     f"transient, not a ranking): {which}")
    if any(not math.isfinite(r.get("first_mode_damping", math.nan)) for r in result.rows):
        notes.append("n/a mode-1 damping: no oscillatory closed-loop pole within 0.7-1.4 x "
                     "the first flexible frequency (the controller moved the mode out of "
                     "that band, or it is overdamped)")
    return notes


def comparison_table(result: ComparisonResult, *, fmt="markdown"):
    """The comparison as a text table.

    The settling columns are the bands of ``result.settings`` (default 0.05 and
    0.01 mm).

    Parameters
    ----------
    result : ComparisonResult
    fmt : {'markdown', 'rst'}, optional
        Markdown pipe table or reStructuredText simple table.

    Returns
    -------
    str

    Examples
    --------
    >>> rows = [{"controller": "none", "modulus_factor": 1.0,
    ...          "tip_settling_time_50um_s": 1.0, "tip_settling_time_10um_s": 2.0,
    ...          "tip_settling_time_05pct_s": 0.5, "tip_rms_after_tf_mm": 0.1,
    ...          "peak_voltage_V": 0.0, "max_real_part_per_s": -0.1,
    ...          "first_mode_damping": 0.1, "min_damping": 0.005}]
    >>> print(comparison_table(ComparisonResult(rows)).splitlines()[0])  # doctest: +ELLIPSIS
    | controller | E/E0 | settle 0.05 mm [s] | settle 0.01 mm [s] | ...
    >>> print(comparison_table(ComparisonResult(rows)).splitlines()[2])
    | none | 1.00 | 1.000 | 2.000 | 0.500 | 0.1000 | 0.0 | -0.100 | 0.1000 | 0.0050 | yes |
    """
    if fmt not in ("markdown", "rst"):
        raise ValueError(f"fmt must be 'markdown' or 'rst', got {fmt!r}")
    columns = _table_columns(result.settings)
    head = [h for _, h, _ in columns]
    body = []
    for r in result.rows:
        cells = []
        for key, _, f in columns:
            v = r.get(key, math.nan)
            if key == "stable":
                real = r.get("max_real_part_per_s", math.nan)
                cells.append("yes" if real < 0 else "UNSTABLE")
            elif isinstance(v, float) and not math.isfinite(v):
                cells.append("diverged" if r.get("diverged") else
                             "n/a" if key == "first_mode_damping" else str(v))
            else:
                cells.append(f.format(v))
        body.append(cells)
    notes = _table_notes(result)
    if fmt == "markdown":
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        lines += ["| " + " | ".join(c) + " |" for c in body]
        lines += ["", *notes] if notes else []
        return "\n".join(lines)
    widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(head)]
    rule = "  ".join("=" * w for w in widths)
    lines = [rule, "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)), rule]
    lines += ["  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True))
              for cells in body]
    lines.append(rule)
    lines += ["", *notes] if notes else []
    return "\n".join(lines)


_COLORS = {"none": "#999999", "pd": "#222222", "lqr": "#7570b3", "ppf": "#d95f02",
           "srf": "#1b9e77"}

#: Legend labels of the controllers of :data:`CONTROLLERS`.
CONTROLLER_LABELS = {"none": "motor only (no PZT)", "pd": "PD on the observer (paper)",
                     "lqr": "LQR on the observer", "ppf": "positive position feedback",
                     "srf": "strain-rate feedback"}


def plot_comparison(result: ComparisonResult):
    """Tip deflection and PZT voltage of every controller on the nominal plant.

    The top panel is the whole record; the middle one the residual vibration after
    ``t_f`` in micrometres, where the controllers differ (during the maneuver the
    quasi-steady deflection, the same for all, hides them); the bottom one the PZT
    voltage.

    Parameters
    ----------
    result : ComparisonResult
        What :func:`compare_controllers` returns.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> res = compare_controllers(modulus_factors=(1.0,), controllers=("none",),
    ...                           plant_modes=4, sample_rate=2000.0, t_end=2.5)
    >>> len(plot_comparison(res).axes)
    3
    """
    if not result.responses:
        raise ValueError("result holds no nominal responses (modulus factor 1 not run)")
    fig = mpl_figure.Figure(figsize=(7.0, 7.0), layout="constrained")
    ax_tip, ax_after, ax_v = fig.subplots(3, 1)
    t_f = result.settings.get("t_f", 2.0)
    unstable = unstable_controllers(result)
    for name, resp in result.responses.items():
        tip, after = resp.outputs["tip"], resp.time >= t_f
        label = CONTROLLER_LABELS.get(name, name) + (" (UNSTABLE on some plant)"
                                                     if name in unstable else "")
        style = {"color": _COLORS.get(name), "linewidth": 1.0, "label": label}
        ax_tip.plot(resp.time, 1e3 * tip, **style)
        ax_after.plot(resp.time[after], 1e6 * tip[after], **style)
        ax_v.plot(resp.time, resp.outputs["v_pa"], **style)
    for ax in (ax_tip, ax_v):
        ax.axvline(t_f, color="#bbbbbb", linewidth=0.8, linestyle=(0, (4, 2)))
    ax_tip.set_ylabel("tip deflection [mm]")
    ax_after.set_ylabel(r"tip after $t_f$ [$\mu$m]")
    ax_v.set_ylabel(r"PZT voltage $v_{pa}$ [V]")
    for ax in (ax_tip, ax_after, ax_v):
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    ax_tip.legend(ncols=2, fontsize=7, loc="upper right")
    angle = result.settings.get("theta_f_deg", 60.0)
    ax_tip.set_title(f"fast-loop controllers, {angle:g} deg in {t_f:g} s (nominal plant)")
    return fig


def plot_sensitivity(result: ComparisonResult, metric="tip_rms_after_tf_mm"):
    """A metric of every controller against the plant's modulus factor.

    Parameters
    ----------
    result : ComparisonResult
    metric : str, optional
        A numeric entry of the rows, e.g. ``tip_rms_after_tf_mm`` (default),
        ``peak_voltage_V``, ``tip_settling_time_50um_s`` or ``first_mode_damping``.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rows = [{"controller": "pd", "modulus_factor": f, "tip_rms_after_tf_mm": 0.03 * f}
    ...         for f in (0.8, 1.0, 1.2)]
    >>> len(plot_sensitivity(ComparisonResult(rows)).axes[0].get_lines())
    1
    """
    available = sorted({k for r in result.rows for k, v in r.items()
                        if isinstance(v, (int, float)) and not isinstance(v, bool)}
                       - {"modulus_factor"})
    if metric not in available:
        raise ValueError(f"metric must be one of the rows' entries {available}, got {metric!r}")
    fig = mpl_figure.Figure(figsize=(4.8, 3.4), layout="constrained")
    ax = fig.add_subplot()
    names = list(dict.fromkeys(r["controller"] for r in result.rows))
    for name in names:
        rows = sorted((r for r in result.rows if r["controller"] == name),
                      key=lambda r: r["modulus_factor"])
        ax.plot([r["modulus_factor"] for r in rows], [r.get(metric, math.nan) for r in rows],
                marker="o", markersize=3, color=_COLORS.get(name),
                label=CONTROLLER_LABELS.get(name, name))
    ax.set_xlabel("plant beam modulus / design modulus")
    ax.set_ylabel(metric_label(metric))
    ax.legend(fontsize=7)
    return fig


def write_comparison(result: ComparisonResult, out, *, dpi=150):
    """Write the comparison into ``out``; returns ``{name: path}``.

    ``comparison.json`` (:meth:`ComparisonResult.to_dict`: rows, tunings, settings;
    strict JSON, non-finite numbers as strings, the :data:`COMPARISON_FORMAT` header;
    read it with :func:`read_comparison`), ``comparison.md``
    (:func:`comparison_table`), ``comparison.png`` (:func:`plot_comparison`) and
    ``sensitivity.png`` (:func:`plot_sensitivity`).

    Parameters
    ----------
    result : ComparisonResult
        What :func:`compare_controllers` returns.
    out : str or os.PathLike
        Output folder, created if missing.
    dpi : int, optional
        Resolution of the figures (default 150).

    Examples
    --------
    >>> import tempfile
    >>> rows = [{"controller": "none", "modulus_factor": 1.0, "tip_rms_after_tf_mm": 0.1}]
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     sorted(write_comparison(ComparisonResult(rows), tmp))
    ['json', 'sensitivity', 'table']
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "comparison.json", "table": out / "comparison.md"}
    _json.write(paths["json"], result.to_dict())
    _files.write_text(paths["table"], comparison_table(result) + "\n")
    if result.responses:
        paths["figure"] = out / "comparison.png"
        _files.save_figure(plot_comparison(result), paths["figure"], dpi=dpi)
    paths["sensitivity"] = out / "sensitivity.png"
    _files.save_figure(plot_sensitivity(result), paths["sensitivity"], dpi=dpi)
    return paths
