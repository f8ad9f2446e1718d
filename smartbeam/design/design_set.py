"""Design sets: the four designs of the composite controller, made and stored together.

:func:`design_all` runs the fast feedback, both observers and the sliding surface
from one set of requirements; :func:`default_design` does it with
:data:`DEFAULT_REQUIREMENTS` (the paper case's documented choices), whose keys are
the keywords of :func:`design_all`. A :class:`DesignSet` is saved and read as a
``smartbeam-design`` JSON document (:mod:`smartbeam.design.documents`).
"""

from __future__ import annotations

import dataclasses
import math

from .. import _json
from .._compat import renamed_keywords
from .._json import FileFormatError
from ..exceptions import DesignInfeasibleError
from ..trajectory import QuinticTrajectory
from .documents import FORMAT_NAME, FORMAT_VERSION, READABLE_VERSIONS, upgrade_v1
from .fast_feedback import FastFeedbackDesign, design_fast_feedback, maneuver_initial_set
from .inputs import damping_ratio, maneuver_acceleration, positive
from .observer_gains import ObserverDesign, design_fast_observer, design_slow_observer
from .sliding_surface import SlidingModeDesign, design_sliding_surface

__all__ = [
    "DEFAULT_REQUIREMENTS",
    "DesignSet",
    "default_design",
    "design_all",
    "gentler_maneuver",
]

_PARTS = (("fast_feedback", FastFeedbackDesign), ("slow_observer", ObserverDesign),
          ("fast_observer", ObserverDesign), ("sliding_mode", SlidingModeDesign))
#: Metadata keys renamed since format version 1 (old -> new).
_V1_METADATA = {"slow_observer_decay": "slow_observer_decay_rate",
                "fast_observer_decay": "fast_observer_decay_rate"}


def _current_layout(data, source):
    """A design-set document in the current layout (version 1 upgraded), or an error."""
    if not isinstance(data, dict):
        raise FileFormatError(f"{source} is not a {FORMAT_NAME!r} document (got a "
                              f"{type(data).__name__})")
    if "format" not in data and "type" in data:  # version 1: "type" and "version" keys
        if data["type"] != "DesignSet":
            raise FileFormatError(f"{source} is not a {FORMAT_NAME!r} document (it is a "
                                  f"{data['type']!r} dict)")
        header = {"format": {"name": FORMAT_NAME, "version": data.get("version")}}
        _json.check_format(header, FORMAT_NAME, READABLE_VERSIONS, source=source)
        data = upgrade_v1(data)
        metadata = data.get("metadata")
        if isinstance(metadata, dict):
            data["metadata"] = {_V1_METADATA.get(k, k): v for k, v in metadata.items()}
        return data
    _json.check_format(data, FORMAT_NAME, READABLE_VERSIONS, source=source)
    return data


@dataclasses.dataclass(frozen=True, eq=False)
class DesignSet:
    """The gains of the composite controller: fast feedback, observers, sliding surface.

    Attributes
    ----------
    fast_feedback : FastFeedbackDesign
    slow_observer : ObserverDesign
    fast_observer : ObserverDesign
    sliding_mode : SlidingModeDesign
    metadata : dict
        ``n_modes``, ``epsilon``, the arguments of :func:`design_all`, the arm
        (``arm``: its ``smartbeam-arm`` document) and the maneuver (``maneuver``:
        ``theta_0``, ``theta_f`` [rad], ``t_f`` [s], ``peak_acceleration``
        [rad/s^2]).

    Examples
    --------
    >>> import json, smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> gains = smartbeam.design_all(model, decay_rate=2.0, min_damping=0.05, bandwidth=6.0)
    >>> gains.to_dict()["format"]
    {'name': 'smartbeam-design', 'version': 2}
    >>> again = smartbeam.DesignSet.from_dict(json.loads(json.dumps(gains.to_dict())))
    >>> bool((again.fast_feedback.gain == gains.fast_feedback.gain).all())
    True
    """

    fast_feedback: FastFeedbackDesign
    slow_observer: ObserverDesign
    fast_observer: ObserverDesign
    sliding_mode: SlidingModeDesign
    metadata: dict = dataclasses.field(default_factory=dict)

    @property
    def params(self):
        """The :class:`~smartbeam.ArmParameters` the design was made for, or None (a design
        set of an earlier release, or built by hand)."""
        data = (self.metadata or {}).get("arm")
        if data is None:
            return None
        from ..model.parameters import ArmParameters

        return ArmParameters.from_dict(data, source="the design set's arm")

    @property
    def maneuver(self):
        """The :class:`~smartbeam.QuinticTrajectory` the design was sized for, or None."""
        data = (self.metadata or {}).get("maneuver")
        if not data:
            return None
        return QuinticTrajectory(float(data["theta_0"]), float(data["theta_f"]),
                                 float(data["t_f"]))

    def to_dict(self):
        """The ``smartbeam-design`` document of all designs (JSON-ready, version 2)."""
        return {
            "format": {"name": FORMAT_NAME, "version": FORMAT_VERSION},
            "metadata": _json.encode(self.metadata),
            **{name: getattr(self, name).to_dict() for name, _ in _PARTS},
        }

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict`; also reads version-1 dicts (the first release's).

        Parameters
        ----------
        data : dict
            A decoded JSON document.
        source : str, optional
            What to call it in error messages (a file name).

        Raises
        ------
        smartbeam._json.FileFormatError
            If ``data`` is not a ``smartbeam-design`` document, is of a version this
            release does not read, or lacks a field (each named in the message).
        """
        data = _current_layout(data, source)
        parts = {}
        for name, part in _PARTS:
            if name not in data:
                raise FileFormatError(f"{source}: the design set has no field {name!r}")
            parts[name] = part.from_dict(data[name], source=f"{source} [{name}]")
        metadata = _json.decode(data.get("metadata", {}))
        if not isinstance(metadata, dict):
            raise FileFormatError(f"{source}: field 'metadata' is not a mapping")
        return cls(**parts, metadata=metadata)

    def to_file(self, path):
        """Write the design set to ``path`` as a JSON document (see :meth:`to_dict`)."""
        _json.write(path, self.to_dict())

    @classmethod
    def from_file(cls, path):
        """Read a design set written by :meth:`to_file` or ``smartbeam design --out``.

        Raises
        ------
        smartbeam._json.FileFormatError
            If the file cannot be read, is not JSON, or is not a readable
            ``smartbeam-design`` document (the message names the file).
        """
        return cls.from_dict(_json.read(path), source=str(path))


def _maneuver_record(trajectory, acceleration):
    return {"theta_0": float(trajectory.theta_0), "theta_f": float(trajectory.theta_f),
            "t_f": float(trajectory.t_f),
            "theta_f_deg": math.degrees(trajectory.theta_f - trajectory.theta_0),
            "peak_acceleration": float(acceleration)}


def gentler_maneuver(trajectory, factor):
    """The move time and the angle that cut a maneuver's peak acceleration by ``factor``.

    The fast loop's initial set and the sliding surface's reference-acceleration
    bound are proportional to the peak acceleration ``10 / sqrt(3) theta / t_f^2``;
    a requirement that holds for ``factor`` times the maneuver's holds for the same
    angle flown in ``t_f / sqrt(factor)`` and for ``factor`` times the angle in
    ``t_f``.

    Parameters
    ----------
    trajectory : QuinticTrajectory
    factor : float
        ``0 < factor <= 1``: the fraction of the peak acceleration that works.

    Returns
    -------
    dict
        ``t_f`` [s] (same angle) and ``theta_f_deg`` [deg] (same time).

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory
    >>> out = gentler_maneuver(QuinticTrajectory.from_degrees(0, 90, 1.0), 0.25)
    >>> round(out["t_f"], 12), round(out["theta_f_deg"], 12)
    (2.0, 22.5)
    """
    factor = positive("factor", factor, allow_none=False)
    angle = math.degrees(abs(trajectory.theta_f - trajectory.theta_0))
    return {"t_f": trajectory.t_f / math.sqrt(factor), "theta_f_deg": angle * factor}


def _maneuver_relaxation(err, trajectory, needed_voltage, v_max, model):
    """``err`` with the maneuver added to its relaxations, when the maneuver can fix it."""
    if needed_voltage is not None:
        limit = v_max
        if limit is None:
            params = getattr(getattr(model, "arm", None), "params", None)
            limit = getattr(params, "voltage_limit", None)
        if limit is None or not needed_voltage > limit:
            return err
        factor = float(limit) / float(needed_voltage)
        what = (f"the PZT voltage needed for this maneuver is {needed_voltage:.4g} V against "
                f"v_max = {float(limit):.4g} V (the fast loop's initial set is the "
                "quasi-steady deflection of the maneuver's peak torque)")
    elif "max_reference_acceleration" in err.relaxations:
        acc_max = err.relaxations["max_reference_acceleration"]
        factor = acc_max / maneuver_acceleration(trajectory)
        what = (f"the sliding surface's torque bound for its peak acceleration of "
                f"{maneuver_acceleration(trajectory):.4g} rad/s^2 exceeds the torque limit")
    else:
        return err
    if not 0 < factor < 1:
        return err
    margin = 0.99  # the relaxation is exact; keep clear of the boundary
    gentler = gentler_maneuver(trajectory, factor * margin)
    angle = math.degrees(abs(trajectory.theta_f - trajectory.theta_0))
    text = str(err).rstrip()
    stop = "" if text.endswith(".") else "."
    message = (f"{text}{stop} Or design for a gentler maneuver: {what}; fly the "
               f"{angle:.4g}-degree move in t_f >= {gentler['t_f']:.4g} s (now "
               f"{trajectory.t_f:.4g} s), or at most {gentler['theta_f_deg']:.4g} degrees in "
               f"{trajectory.t_f:.4g} s "
               "(design_all(..., trajectory=...), smartbeam design --theta-f-deg/--t-f).")
    return DesignInfeasibleError(message, requirement=err.requirement, status=err.status,
                                 relaxations={**err.relaxations, **gentler})


@renamed_keywords(decay="decay_rate", damping="min_damping",
                  slow_observer_decay="slow_observer_decay_rate",
                  fast_observer_decay="fast_observer_decay_rate")
def design_all(model, *, decay_rate=1.0, min_damping=0.02, v_max=None, bandwidth=4.0,
               disturbance_bound=0.0, inertia_uncertainty=0.0, slow_observer_decay_rate=None,
               fast_observer_decay_rate=None, trajectory=None, solver="CLARABEL"):
    """Design the fast feedback, both observers and the sliding surface in one call.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`.
    decay_rate : float, optional
        Fast-loop decay rate [1/s] (default 1, against about 0.2 open loop).
        (Old name ``decay``: deprecated alias.)
    min_damping : float, optional
        Fast-loop minimum damping ratio (default 0.02, against 0.005 open loop).
        (Old name ``damping``: deprecated alias.)
    v_max : float, optional
        PZT voltage limit [V]; default the arm's ``voltage_limit``.
    bandwidth : float, optional
        Slow-loop bandwidth lambda [rad/s] (default 4).
    disturbance_bound, inertia_uncertainty : float, optional
        See :func:`design_sliding_surface`.
    slow_observer_decay_rate : float, optional
        Decay rate of the slow observer error [1/s]; default ``2 * bandwidth``
        (damping 0.7). (Old name ``slow_observer_decay``: deprecated alias.)
    fast_observer_decay_rate : float, optional
        Decay rate of the fast observer error [1/s]; default ``3 * decay_rate``
        (damping at least ``min_damping``). (Old name ``fast_observer_decay``:
        deprecated alias.)
    trajectory : QuinticTrajectory, optional
        The maneuver to design for (default the paper's, 60 deg in 2 s). It sizes
        the fast loop's initial set (:func:`maneuver_initial_set`: the voltage limit
        holds for torque jumps up to the maneuver's peak torque) and the sliding
        surface's reference acceleration bound (``max_reference_acceleration`` =
        its peak acceleration, ``10 / sqrt(3) |theta_f - theta_0| / t_f^2``).
    solver : {'CLARABEL', 'SCS'}, optional
        Conic solver.

    Returns
    -------
    DesignSet

    Raises
    ------
    ValueError, SplitError
        From the individual designs.
    DesignInfeasibleError
        From the individual designs; when the voltage or the torque limit is what
        fails, the message also names the maneuver as a relaxation (the shortest
        move time and the largest angle that work), and ``relaxations`` holds them
        as ``t_f`` [s] and ``theta_f_deg`` [deg].

    Warns
    -----
    FutureWarning
        If a deprecated keyword name is used.

    See Also
    --------
    design_fast_feedback, design_slow_observer, design_fast_observer, design_sliding_surface

    Examples
    --------
    >>> import json, smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> gains = design_all(model)
    >>> gains.metadata["fast_observer_decay_rate"]
    3.0
    >>> DesignSet.from_dict(json.loads(json.dumps(gains.to_dict()))).sliding_mode.slope
    4.0
    >>> move = smartbeam.QuinticTrajectory.from_degrees(0.0, 90.0, 2.0)
    >>> fast = design_all(model, trajectory=move)
    >>> fast.sliding_mode.max_reference_acceleration == move.peak_acceleration
    True
    >>> fast.maneuver == move
    True
    """
    decay_rate = positive("decay_rate", decay_rate, allow_none=False)
    min_damping = damping_ratio("min_damping", min_damping)
    bandwidth = positive("bandwidth", bandwidth, allow_none=False)
    if slow_observer_decay_rate is None:
        slow_observer_decay_rate = 2.0 * bandwidth
    if fast_observer_decay_rate is None:
        fast_observer_decay_rate = 3.0 * decay_rate
    trajectory = QuinticTrajectory.paper() if trajectory is None else trajectory
    acceleration = maneuver_acceleration(trajectory)
    initial_set = maneuver_initial_set(model, trajectory=trajectory)
    try:
        fast = design_fast_feedback(model, decay_rate=decay_rate, min_damping=min_damping,
                                    v_max=v_max, initial_set=initial_set, solver=solver)
    except DesignInfeasibleError as err:
        raise _maneuver_relaxation(err, trajectory, err.relaxations.get("v_max"), v_max,
                                   model) from None
    fast = dataclasses.replace(fast, requirements={**fast.requirements,
                                                   "initial_set": "maneuver"})
    try:
        smc = design_sliding_surface(model, bandwidth=bandwidth,
                                     disturbance_bound=disturbance_bound,
                                     inertia_uncertainty=inertia_uncertainty,
                                     max_reference_acceleration=acceleration)
    except DesignInfeasibleError as err:
        raise _maneuver_relaxation(err, trajectory, None, None, model) from None
    slow_obs = design_slow_observer(model, decay_rate=slow_observer_decay_rate, min_damping=0.7,
                                    solver=solver)
    fast_obs = design_fast_observer(model, decay_rate=fast_observer_decay_rate,
                                    min_damping=min_damping, solver=solver)
    metadata = {
        "n_modes": int(getattr(model, "n_modes", fast.n_modes)),
        "epsilon": float(getattr(model, "epsilon", float("nan"))),
        "decay_rate": decay_rate, "min_damping": min_damping,
        "v_max": fast.requirements["v_max"],
        "bandwidth": bandwidth, "disturbance_bound": disturbance_bound,
        "inertia_uncertainty": inertia_uncertainty,
        "slow_observer_decay_rate": slow_observer_decay_rate,
        "fast_observer_decay_rate": fast_observer_decay_rate,
        "maneuver": _maneuver_record(trajectory, acceleration),
    }
    params = getattr(getattr(model, "arm", None), "params", None)
    if params is not None and hasattr(params, "to_dict"):
        metadata["arm"] = params.to_dict()
    return DesignSet(fast_feedback=fast, slow_observer=slow_obs, fast_observer=fast_obs,
                     sliding_mode=smc, metadata=metadata)


#: Default design requirements: those of the paper case (the paper tunes by hand and
#: gives no numbers; these are documented choices). The keys are keywords of
#: :func:`design_all`. Fast loop: decay rate 4 1/s (the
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
DEFAULT_REQUIREMENTS = {
    "decay_rate": 4.0,
    "min_damping": 0.1,
    "bandwidth": 2 * math.pi * 1.0,
    "disturbance_bound": 0.05,
    "inertia_uncertainty": 0.1,
    "slow_observer_decay_rate": 40.0,
    "fast_observer_decay_rate": 20.0,
}


@renamed_keywords(fast_decay_rate="decay_rate", fast_min_damping="min_damping",
                  slow_bandwidth="bandwidth", slow_observer_decay="slow_observer_decay_rate",
                  fast_observer_decay="fast_observer_decay_rate")
def default_design(model, *, v_max=None, trajectory=None, **requirements):
    """All gains from :data:`DEFAULT_REQUIREMENTS` (the paper case's documented choices).

    Parameters
    ----------
    model : TwoTimeScaleModel
    v_max : float, optional
        PZT voltage limit of the fast design [V] (default the arm's ``voltage_limit``).
    trajectory : QuinticTrajectory, optional
        The maneuver to design for (default the paper's), as in :func:`design_all`.
    **requirements
        Overrides of :data:`DEFAULT_REQUIREMENTS` entries (same keys, the keywords of
        :func:`design_all`). The keys of the first release (``fast_decay_rate``,
        ``fast_min_damping``, ``slow_bandwidth``, ``slow_observer_decay``,
        ``fast_observer_decay``) are deprecated aliases.

    Returns
    -------
    smartbeam.design.DesignSet

    Raises
    ------
    ValueError
        If a key is not one of :data:`DEFAULT_REQUIREMENTS`.

    Warns
    -----
    FutureWarning
        If a deprecated key is used.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 3))
    >>> gains = default_design(model)
    >>> bool(gains.fast_feedback.achieved["decay_rate"] >= 4.0 * (1 - 1e-6))
    True
    """
    unknown = set(requirements) - set(DEFAULT_REQUIREMENTS)
    if unknown:
        raise ValueError(f"unknown design requirement(s) {sorted(unknown)}; allowed: "
                         f"{sorted(DEFAULT_REQUIREMENTS)}")
    d = {**DEFAULT_REQUIREMENTS, **requirements}
    return design_all(model, v_max=model.arm.params.voltage_limit if v_max is None else v_max,
                      trajectory=trajectory, **d)
