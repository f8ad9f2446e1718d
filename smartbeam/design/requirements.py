"""Design requirements: one object for what a design must do on an arm.

A :class:`DesignRequirements` holds the maneuver, the torque and voltage limits, the
sample rate and computation delay, the sensors (encoder resolution, PZT sensor noise),
the uncertainty the arm really has (an :class:`~smartbeam.design.UncertaintyBox`), a
disturbance bound and the performance wanted (fast-loop decay rate and damping), plus
the design choices that follow from them (bandwidth, observer rates, boundary layers,
switching-gain bounds). Every field left ``None`` is *derived from the arm* by
:meth:`DesignRequirements.resolve`, with the rules below (each written once, in this
module):

* first flexible frequency ``omega_1``: the slowest fast frequency of the design
  model's two-time-scale split [rad/s] (``1 / epsilon`` for mass-normalised modes);
* ``bandwidth = 0.1 omega_1``: half the split's separation threshold (0.2);
* ``slow_observer_decay_rate = 2 bandwidth M_hi / M_tt`` (damping 0.7; ``M_hi`` the
  box's largest rigid inertia, ``M_tt`` the design arm's, their ratio at least 1);
* ``decay_rate = 0.1 omega_1``: the first mode's vibration decays as with a damping
  ratio of 0.1; ``min_damping = 0.05``;
* ``fast_observer_decay_rate = 3 decay_rate``;
* boundary layers from the sensors: the slow observer's ``2 q`` (``q`` the encoder
  step: the quantisation error, at most ``q / 2``, stays in a quarter of the layer), the
  fast observer's ``5 sigma_v`` (``sigma_v`` the RMS sensor noise, at least 1 mV), and the
  sliding surface's at least ``4 q (bandwidth + slow_observer_decay_rate)`` (what a
  one-count error gives in ``sigma = lambda e + e_dot`` through the surface and the
  observer's rate estimate, four times over);
* the switching gain covers the box's range of rigid inertia (``inertia_uncertainty`` =
  the largest relative distance of the box's inertias from the design model's, at most
  ``0.5 p / (p + 2 bandwidth)`` with ``p = max(0.2 omega_1, bandwidth)``: the reaching
  condition's error-rate term puts the in-layer pole at ``2 delta bandwidth / (1 - delta)``
  or above, and that pole must stay in the slow time scale; a wider box is left to the
  certification of the nonlinear loop, :func:`smartbeam.auto_design`) and the
  hub reaction torque of the flexible modes that the design model predicts for the
  maneuver (:func:`flexible_reaction_torque`), on top of ``disturbance_bound``;
* the uncertainty: payload from 0 to the arm's value, hub inertia and Young's modulus
  +-10 %, d31 +-20 %, modal damping x0.5-2 (:func:`arm_uncertainty`).

:meth:`DesignRequirements.paper` keeps the paper case's documented numbers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from .._json import decode, encode
from ..exceptions import FileFormatError
from ..model.arm import FlexibleArm
from ..model.parameters import ArmParameters
from ..model.timescale import SEPARATION_THRESHOLDS, split
from ..trajectory import QuinticTrajectory
from .robust_models import rigid_inertia_range
from .uncertainty import UNCERTAIN_PARAMETERS, UncertaintyBox, uncertainty_box

__all__ = [
    "DEFAULT_ENCODER_BITS",
    "DEFAULT_SENSOR_NOISE",
    "DesignRequirements",
    "arm_uncertainty",
    "flexible_reaction_torque",
]

#: Default encoder: 14 bits per turn (a 4096-line quadrature encoder).
DEFAULT_ENCODER_BITS = 14
#: Default RMS noise of the PZT sensor voltage [V].
DEFAULT_SENSOR_NOISE = 0.005

#: Fractions of the first flexible frequency used by the derived defaults.
BANDWIDTH_FRACTION = 0.1
DECAY_FRACTION = 0.1
#: The two-time-scale split's separation threshold (a slow frequency over the first
#: flexible one).
SEPARATION_RATIO = SEPARATION_THRESHOLDS["ratio"][0]
#: Smallest fast-observer boundary layer [V] (an ideal sensor still has a floor).
MIN_FAST_BOUNDARY = 1e-3

_FIELDS_SI = {  # field -> (unit, allowed) for messages
    "torque_limit": "N m", "voltage_limit": "V", "sample_rate": "Hz",
    "computation_delay": "s", "encoder_resolution": "rad", "sensor_noise": "V",
    "disturbance_bound": "N m", "reaction_torque": "N m", "decay_rate": "1/s",
    "min_damping": "-", "bandwidth": "rad/s", "slow_observer_decay_rate": "1/s",
    "fast_observer_decay_rate": "1/s", "slow_observer_boundary": "rad",
    "fast_observer_boundary": "V", "min_boundary_layer": "rad/s",
    "inertia_uncertainty": "-", "final_error": "rad", "settling_time": "s",
}
_POSITIVE = ("sample_rate", "decay_rate", "bandwidth", "slow_observer_decay_rate",
             "fast_observer_decay_rate", "slow_observer_boundary", "fast_observer_boundary",
             "torque_limit", "voltage_limit", "final_error", "settling_time")


def arm_uncertainty(params):
    """The uncertainty an arm really has, by default: payload from 0 to the arm's value,
    hub inertia and the beam's Young's modulus +-10 %, d31 of the patches +-20 %, modal
    damping x0.5-2.

    Parameters
    ----------
    params : ArmParameters

    Returns
    -------
    UncertaintyBox
        Entries the arm does not have (no payload, no patches, no damping) are left out.

    Examples
    --------
    >>> box = arm_uncertainty(ArmParameters.paper().replace(tip_mass=0.1))
    >>> print(box)  # doctest: +NORMALIZE_WHITESPACE
    d31 in [-1.32e-10, -8.8e-11], hub_inertia in [0.09, 0.11], modal_damping in [0.0025, 0.01],
    tip_mass in [0, 0.1], youngs_modulus in [6.84e+10, 8.36e+10]
    """
    box = {"hub_inertia": (0.9 * params.hub_inertia, 1.1 * params.hub_inertia),
           "youngs_modulus": (0.9 * params.beam.youngs_modulus,
                              1.1 * params.beam.youngs_modulus)}
    if params.tip_mass > 0:
        box["tip_mass"] = (0.0, params.tip_mass)
    patch = params.actuator or params.sensor
    if patch is not None:
        box["d31"] = tuple(sorted((0.8 * patch.d31, 1.2 * patch.d31)))
    if params.modal_damping > 0:
        box["modal_damping"] = (0.5 * params.modal_damping,
                                min(2.0 * params.modal_damping, 0.99))
    return uncertainty_box(box, params)


def flexible_reaction_torque(model, trajectory):
    """Peak hub torque of the flexible modes when the hub follows ``trajectory`` [N m].

    With the hub angle prescribed, ``theta = theta_d(t)``, the design model's flexible
    coordinates obey ``M_qq q'' + D_qq q' + K_qq q = -M_qt theta_d''`` and push on the hub
    with ``M_tq q''`` (the hub equation ``M_tt theta'' + M_tq q'' = tau``): the torque the
    rigid-body sliding-mode law sees as a disturbance. It is simulated exactly (linear
    model, first-order hold on the smooth reference) over the move and five periods of
    the first flexible mode after it.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The design model (its ``arm``'s mass, damping and stiffness matrices).
    trajectory : QuinticTrajectory

    Returns
    -------
    float
        ``max_t |M_tq q''(t)|`` [N m]; it is proportional to the move's angle and falls
        with ``t_f`` (as ``t_f^-3`` for a slow move: the quintic's jerk steps at its
        ends).

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(ArmParameters.paper(), 3))
    >>> fast = flexible_reaction_torque(model, QuinticTrajectory.from_degrees(0, 60, 1.0))
    >>> slow = flexible_reaction_torque(model, QuinticTrajectory.from_degrees(0, 60, 2.0))
    >>> bool(fast > 2 * slow > 0)
    True
    """
    import scipy.signal  # not at the top: 0.4 s to import (with scipy.stats)
    arm = model.arm
    mass, stiff, damp = (np.asarray(m, dtype=float) for m in (arm.M, arm.K, arm.D))
    n = mass.shape[0] - 1
    m_qq, m_qt = mass[1:, 1:], mass[1:, 0]
    inv = np.linalg.inv(m_qq)
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-inv @ stiff[1:, 1:], -inv @ damp[1:, 1:]]])
    b = np.r_[np.zeros(n), -inv @ m_qt][:, None]
    c = m_qt @ a[n:, :]  # M_tq q'' = M_tq (rows of q'')
    d = np.array([[m_qt @ b[n:, 0]]])
    omega = float(np.min(np.sqrt(np.abs(np.linalg.eigvals(inv @ stiff[1:, 1:])))))
    t_end = trajectory.t_f + 5.0 * 2.0 * math.pi / omega
    # the reference is smooth: a fine enough grid for its own shape and for the first mode
    n_pts = int(min(20_000, max(2_000, 40.0 * t_end * omega / (2 * math.pi))))
    t = np.linspace(0.0, t_end, n_pts)
    acc = np.asarray(trajectory.acceleration(t), dtype=float)
    _, y, _ = scipy.signal.lsim((a, b, c[None, :], d), acc, t)
    return float(np.max(np.abs(y)))


def _number(name, value, *, positive=False, allow_none=True, allow_inf=False):
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"DesignRequirements.{name} must be given")
    if isinstance(value, bool):
        raise ValueError(f"DesignRequirements.{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"DesignRequirements.{name} must be a number "
                         f"[{_FIELDS_SI.get(name, '')}], got {value!r}") from None
    if math.isnan(x) or (math.isinf(x) and not allow_inf) or x < 0 or (positive and x == 0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"DesignRequirements.{name} must be finite and {bound} "
                         f"[{_FIELDS_SI.get(name, '')}], got {value!r}")
    return x


@dataclasses.dataclass(frozen=True)
class DesignRequirements:
    """What a design must do on an arm: maneuver, limits, sampling, sensors, uncertainty,
    disturbance and performance, with the design choices that follow from them.

    Every field left ``None`` is derived from the arm by :meth:`resolve` (rules in the
    module notes). A design made from requirements records its resolved requirements
    (``DesignSet.requirements``), and every command that reads a gains file uses them.

    Parameters
    ----------
    maneuver : QuinticTrajectory, optional
        The move to design for (default 60 degrees in 2 s).
    torque_limit, voltage_limit : float, optional
        Hub torque [N m] and PZT voltage [V] limits (default the arm's).
    sample_rate : float, optional
        Controller and observer rate [Hz] (default 10 kHz).
    computation_delay : float, optional
        Delay from sampling to applying the output [s] (default 0; at most one period).
        Every loop built from the design simulates and certifies it
        (:func:`smartbeam.build_loop`: the plant's exact discretisation with the delayed
        command).
    encoder_resolution : float, optional
        Encoder step [rad] (default ``2 pi / 2**14``; 0 for an ideal encoder).
    sensor_noise : float, optional
        RMS noise of the PZT sensor voltage [V] (default 5 mV).
    uncertainty : mapping or UncertaintyBox, optional
        The plant parameters' ranges the design must hold over, ``name -> (low, high)``
        (default :func:`arm_uncertainty`; an empty mapping for none).
    disturbance_bound : float, optional
        External hub disturbance torque bound [N m] (default 0).
    reaction_torque : float, optional
        Bound of the flexible modes' hub torque [N m] (default
        :func:`flexible_reaction_torque` of the design model and the maneuver).
    decay_rate, min_damping : float, optional
        Fast-loop performance wanted: decay rate [1/s] and damping ratio of its poles.
    bandwidth : float, optional
        Slow tracking bandwidth lambda [rad/s].
    slow_observer_decay_rate, fast_observer_decay_rate : float, optional
        Observer error decay rates [1/s].
    slow_observer_boundary, fast_observer_boundary : float, optional
        Observer boundary layers [rad] and [V].
    min_boundary_layer : float, optional
        Smallest boundary layer of the sliding surface [rad/s].
    inertia_uncertainty : float, optional
        Relative rigid-inertia error the switching gain covers, in [0, 1).
    final_error : float, optional
        Largest hub-angle error [rad] at ``t_f + settling_time`` (default 1 % of the move,
        at least four encoder steps).
    settling_time : float, optional
        Time after ``t_f`` [s] within which the sliding variable is back inside its
        boundary layer (default ``5 / bandwidth``).
    resolved : bool, optional
        Set by :meth:`resolve` on the requirements it returns (every field filled);
        leave it False.

    Examples
    --------
    >>> import smartbeam
    >>> req = DesignRequirements.paper()
    >>> req.bandwidth, req.decay_rate, req.uncertainty.dim
    (6.283185307179586, 4.0, 0)
    >>> arm = ArmParameters.paper()
    >>> mine = DesignRequirements().resolve(arm)
    >>> bool(mine.bandwidth < 0.2 * smartbeam.FlexibleArm(arm, 3).natural_frequencies()[1])
    True
    >>> DesignRequirements.from_dict(mine.to_dict()) == mine
    True
    """

    maneuver: QuinticTrajectory | None = None
    torque_limit: float | None = None
    voltage_limit: float | None = None
    sample_rate: float = 10_000.0
    computation_delay: float = 0.0
    encoder_resolution: float = 2.0 * math.pi / 2**DEFAULT_ENCODER_BITS
    sensor_noise: float = DEFAULT_SENSOR_NOISE
    uncertainty: UncertaintyBox | Mapping | None = None
    disturbance_bound: float = 0.0
    reaction_torque: float | None = None
    decay_rate: float | None = None
    min_damping: float | None = None
    bandwidth: float | None = None
    slow_observer_decay_rate: float | None = None
    fast_observer_decay_rate: float | None = None
    slow_observer_boundary: float | None = None
    fast_observer_boundary: float | None = None
    min_boundary_layer: float | None = None
    inertia_uncertainty: float | None = None
    final_error: float | None = None
    settling_time: float | None = None
    #: True once :meth:`resolve` has filled every field (a paper or hand-made set may
    #: also be complete).
    resolved: bool = False

    def __post_init__(self):
        if self.maneuver is not None and not isinstance(self.maneuver, QuinticTrajectory):
            raise ValueError(f"DesignRequirements.maneuver must be a QuinticTrajectory, got "
                             f"{type(self.maneuver).__name__}")
        for name in _FIELDS_SI:
            value = getattr(self, name)
            checked = _number(name, value, positive=name in _POSITIVE,
                              allow_inf=name in ("torque_limit", "voltage_limit"))
            if checked is not None:
                object.__setattr__(self, name, checked)
        if self.min_damping is not None and not self.min_damping < 1:
            raise ValueError(f"DesignRequirements.min_damping must be in [0, 1), got "
                             f"{self.min_damping!r}")
        if self.inertia_uncertainty is not None and not self.inertia_uncertainty < 1:
            raise ValueError(f"DesignRequirements.inertia_uncertainty must be in [0, 1), got "
                             f"{self.inertia_uncertainty!r}")
        if self.computation_delay > 1.0 / self.sample_rate * (1 + 1e-12):
            raise ValueError(f"DesignRequirements.computation_delay must be at most one sample "
                             f"period ({1.0 / self.sample_rate:.4g} s), got "
                             f"{self.computation_delay!r}")
        unc = self.uncertainty
        if unc is not None and not isinstance(unc, UncertaintyBox):
            if not isinstance(unc, Mapping):
                raise ValueError("DesignRequirements.uncertainty must be a mapping name -> "
                                 f"(low, high) or an UncertaintyBox, got {unc!r}")
            object.__setattr__(self, "uncertainty", _structural_box(unc))

    # ----------------------------------------------------------------- constructors
    @classmethod
    def paper(cls):
        """The paper case's documented requirements (the toolbox's choices for the
        paper, which tunes by hand): fast-loop decay 4 1/s and damping 0.1, 1 Hz
        tracking bandwidth, disturbance bound 0.05 N m, 10 % inertia uncertainty,
        observers at 40 and 20 1/s, boundary layers 1e-4 rad and 50 mV, ideal sensors,
        no uncertainty box, 60 degrees in 2 s at 10 kHz.

        Returns
        -------
        DesignRequirements
        """
        return cls(maneuver=QuinticTrajectory.paper(), encoder_resolution=0.0,
                   sensor_noise=0.0, uncertainty={}, disturbance_bound=0.05,
                   reaction_torque=0.0, decay_rate=4.0, min_damping=0.1,
                   bandwidth=2 * math.pi * 1.0, slow_observer_decay_rate=40.0,
                   fast_observer_decay_rate=20.0, slow_observer_boundary=1e-4,
                   fast_observer_boundary=0.05, min_boundary_layer=0.0,
                   inertia_uncertainty=0.1)

    def replace(self, **changes):
        """A copy with ``changes`` (derived fields that depend on them are re-derived by
        :meth:`resolve` only if they are reset to None)."""
        return dataclasses.replace(self, **changes, resolved=False)

    # ---------------------------------------------------------------- derivation
    @property
    def box(self):
        """The uncertainty as an :class:`UncertaintyBox` (None if not resolved yet and
        left to the default; an empty box for none)."""
        return self.uncertainty

    def resolve(self, arm, model=None):
        """These requirements with every ``None`` field derived from the arm.

        Parameters
        ----------
        arm : ArmParameters or TwoTimeScaleModel
            The arm; a split model is also its design model.
        model : TwoTimeScaleModel, optional
            The design model (default ``split(FlexibleArm(arm, 3))``): its first
            flexible frequency and its reaction torque.

        Returns
        -------
        DesignRequirements
            With ``resolved=True``; resolving again returns it unchanged.
        """
        if hasattr(arm, "arm") and hasattr(arm, "slow_inertia"):
            model, params = arm, arm.arm.params
        elif isinstance(arm, ArmParameters):
            params = arm
        else:
            raise ValueError(f"arm must be an ArmParameters or a split model, got "
                             f"{type(arm).__name__}")
        if self.resolved:
            return self
        if model is None:
            model = split(FlexibleArm(params, 3))
        omega_1 = float(model.slowest_fast_frequency)
        v = {}
        v["maneuver"] = self.maneuver or QuinticTrajectory.paper()
        v["torque_limit"] = self.torque_limit or params.torque_limit
        v["voltage_limit"] = self.voltage_limit or params.voltage_limit
        box = self.uncertainty
        if box is None:
            box = arm_uncertainty(params)
        elif box.dim:
            box = uncertainty_box(box, params, what="DesignRequirements.uncertainty")
        v["uncertainty"] = box
        m0 = model.slow_inertia
        lo, hi = rigid_inertia_range(params, box) if box.dim else (m0, m0)
        v["bandwidth"] = self.bandwidth or BANDWIDTH_FRACTION * omega_1
        # a faster observer keeps the rate estimate of the box's heaviest arm from lagging
        v["slow_observer_decay_rate"] = self.slow_observer_decay_rate or \
            2.0 * v["bandwidth"] * max(1.0, hi / m0)
        v["decay_rate"] = self.decay_rate or DECAY_FRACTION * omega_1
        v["min_damping"] = 0.05 if self.min_damping is None else self.min_damping
        v["fast_observer_decay_rate"] = self.fast_observer_decay_rate or 3.0 * v["decay_rate"]
        q = self.encoder_resolution
        v["slow_observer_boundary"] = self.slow_observer_boundary or max(2.0 * q, 1e-6)
        v["fast_observer_boundary"] = self.fast_observer_boundary or max(
            5.0 * self.sensor_noise, MIN_FAST_BOUNDARY)
        v["min_boundary_layer"] = (4.0 * q * (v["bandwidth"] + v["slow_observer_decay_rate"])
                                   if self.min_boundary_layer is None
                                   else self.min_boundary_layer)
        if self.inertia_uncertainty is None:
            delta = max(hi / m0 - 1.0, 1.0 - lo / m0, 0.0)
            # the reaching condition's error-rate term puts the sliding surface's in-layer
            # pole at >= 2 delta lambda / (1 - delta) at least: keep it in the slow time
            # scale (design_sliding_surface's pole target), else cover what can be covered
            target = max(SEPARATION_RATIO * omega_1, v["bandwidth"])
            largest = 0.5 * target / (target + 2.0 * v["bandwidth"])
            if delta > largest:
                delta = largest
            v["inertia_uncertainty"] = delta
        v["reaction_torque"] = (flexible_reaction_torque(model, v["maneuver"])
                                if self.reaction_torque is None else self.reaction_torque)
        angle = abs(v["maneuver"].theta_f - v["maneuver"].theta_0)
        v["final_error"] = self.final_error or max(0.01 * angle, 4.0 * q, 1e-4)
        v["settling_time"] = self.settling_time or 5.0 / v["bandwidth"]
        return dataclasses.replace(self, **v, resolved=True)

    def design_keywords(self):
        """The keywords of :func:`smartbeam.design_all` these (resolved) requirements give.

        Returns
        -------
        dict
            ``decay_rate``, ``min_damping``, ``v_max``, ``bandwidth``,
            ``disturbance_bound`` (the external bound plus the reaction torque),
            ``inertia_uncertainty``, the observer decay rates, ``trajectory``,
            ``torque_limit`` and ``min_boundary_layer``.

        Raises
        ------
        ValueError
            If the requirements are not resolved (:meth:`resolve`).
        """
        if not self.resolved:
            raise ValueError("resolve the DesignRequirements for the arm first "
                             "(DesignRequirements.resolve(arm))")
        return {
            "decay_rate": self.decay_rate, "min_damping": self.min_damping,
            "v_max": self.voltage_limit, "bandwidth": self.bandwidth,
            "disturbance_bound": self.disturbance_bound + self.reaction_torque,
            "inertia_uncertainty": self.inertia_uncertainty,
            "slow_observer_decay_rate": self.slow_observer_decay_rate,
            "fast_observer_decay_rate": self.fast_observer_decay_rate,
            "trajectory": self.maneuver, "torque_limit": self.torque_limit,
            "min_boundary_layer": self.min_boundary_layer,
        }

    # ----------------------------------------------------------------------- files
    def to_dict(self):
        """JSON-ready dict (SI units; the maneuver as ``theta_0``, ``theta_f`` [rad] and
        ``t_f`` [s]; the uncertainty as ``{name: [low, high]}``; None for a field left to
        be derived)."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "maneuver" and value is not None:
                value = {"theta_0": value.theta_0, "theta_f": value.theta_f, "t_f": value.t_f}
            elif f.name == "uncertainty" and value is not None:
                value = value.to_dict()
            out[f.name] = value
        return encode(out)

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        data : dict
        source : str, optional
            What to call it in error messages.

        Raises
        ------
        smartbeam.FileFormatError
            If ``data`` is not a mapping, names an unknown field or holds a bad value.
        """
        if not isinstance(data, Mapping):
            raise FileFormatError(f"{source}: the design requirements are not a mapping")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise FileFormatError(f"{source}: unknown design requirement(s) {sorted(unknown)}")
        values = decode(dict(data))
        try:
            man = values.get("maneuver")
            if man is not None:
                values["maneuver"] = QuinticTrajectory(float(man["theta_0"]),
                                                       float(man["theta_f"]),
                                                       float(man["t_f"]))
            resolved = bool(values.pop("resolved", False))
            req = cls(**values)
        except (KeyError, TypeError, ValueError) as err:
            raise FileFormatError(f"{source}: bad design requirements: {err}") from None
        return dataclasses.replace(req, resolved=resolved) if resolved else req

    def summary(self):
        """Lines describing the (resolved) requirements, for reports and the command
        line."""
        m = self.maneuver
        lines = []
        if m is not None:
            lines.append(f"maneuver {math.degrees(m.theta_f - m.theta_0):.4g} deg in "
                         f"{m.t_f:.4g} s")
        def fmt(name, unit):
            value = getattr(self, name)
            return f"{name} = {'derived' if value is None else f'{value:.4g}'} {unit}".rstrip()
        lines.append(", ".join(fmt(n, u) for n, u in (
            ("torque_limit", "N m"), ("voltage_limit", "V"), ("sample_rate", "Hz"),
            ("computation_delay", "s"))))
        lines.append(", ".join(fmt(n, u) for n, u in (
            ("encoder_resolution", "rad"), ("sensor_noise", "V"),
            ("disturbance_bound", "N m"), ("reaction_torque", "N m"))))
        lines.append(", ".join(fmt(n, u) for n, u in (
            ("decay_rate", "1/s"), ("min_damping", ""), ("bandwidth", "rad/s"),
            ("slow_observer_decay_rate", "1/s"), ("fast_observer_decay_rate", "1/s"))))
        lines.append(", ".join(fmt(n, u) for n, u in (
            ("slow_observer_boundary", "rad"), ("fast_observer_boundary", "V"),
            ("min_boundary_layer", "rad/s"), ("inertia_uncertainty", ""))))
        box = self.uncertainty
        lines.append("uncertainty: " + ("derived from the arm" if box is None else
                                        (str(box) if box.dim else "none")))
        return lines


def _structural_box(mapping):
    """A mapping as an :class:`UncertaintyBox`, checked for names and ranges only (the
    values are checked against the arm by :meth:`DesignRequirements.resolve`)."""
    names, lows, highs = [], [], []
    for name in sorted(mapping):
        if name not in UNCERTAIN_PARAMETERS:
            raise ValueError(f"DesignRequirements.uncertainty names an unknown parameter "
                             f"{name!r}; allowed: {sorted(UNCERTAIN_PARAMETERS)}")
        try:
            lo, hi = (float(x) for x in mapping[name])
        except (TypeError, ValueError):
            raise ValueError(f"DesignRequirements.uncertainty[{name!r}] must be a (low, high) "
                             f"pair of numbers, got {mapping[name]!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"DesignRequirements.uncertainty[{name!r}] = ({lo!r}, {hi!r}): "
                             "the ends must be finite with low <= high")
        names.append(name)
        lows.append(lo)
        highs.append(hi)
    return UncertaintyBox(tuple(names), tuple(lows), tuple(highs))
