"""Observer gains: the linear injections of the slow and fast observers.

The observer gains (paper section 3.3, linear part) come from the dual of the
feedback problem of :mod:`smartbeam.design.lmi`: the error dynamics ``A - L C``
have the eigenvalues of ``A' - C' L'``, a state-feedback design for ``(A', C')``
with the same pole regions (decay rate, damping ratio, natural frequency) and an
optional bound on ``||L||``. :func:`design_slow_observer` estimates theta_dot from
theta on the rigid body; :func:`design_fast_observer` estimates the fast state from
the PZT sensor voltage ``v_ps``.

The LMI problems are built once and re-solved: :data:`OBSERVER_ENGINES` keeps the
engines of the last designs, one per observed system (state and output matrices,
the box's models, the Lyapunov choice), and a design of the same system with other
numbers (decay rate, damping, gain bound) sets the cvxpy Parameters of the problem
already built. The answer is the one a new problem gives, to the solver's tolerance.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import warnings

import numpy as np

from .. import _validate
from .._lazy import control
from ..exceptions import InputTypeError, ObserverTimeScaleWarning
from ..gains.documents import ResultFields, encode_result
from .extended_lmi import VertexRegionEngine, check_lyapunov
from .inputs import positive
from .lmi import (
    RegionEngine,
    check_objective,
    check_solver,
    region_spec,
    sort_poles,
    time_scale,
)
from .robust import check_interior, robust_polytope

__all__ = [
    "OBSERVER_ENGINES",
    "OBSERVER_TIME_SCALE_RATIO",
    "ObserverDesign",
    "ObserverEngines",
    "check_observer_time_scale",
    "design_fast_observer",
    "design_observer_gains",
    "design_slow_observer",
]


@dataclasses.dataclass(frozen=True, eq=False)
class ObserverDesign:
    """Linear observer gain ``L`` with error dynamics ``e' = (A - L C) e``.

    Attributes
    ----------
    gain : ndarray, shape (n_states, n_outputs)
        L.
    error_poles : ndarray of complex
        Eigenvalues of ``A - L C`` [rad/s].
    achieved : dict
        ``decay_rate``, ``min_damping``, ``max_frequency``, ``gain_norm``
        (numpy, from ``A - L C``).
    requirements : dict
        The specification and objective.
    X : ndarray
        Certificate: ``(A - L C)' X + X (A - L C) + 2 decay_rate X < 0`` (X is
        the Lyapunov matrix of the error, V = e' X e).
    Y : ndarray
        ``Y = -L' X`` of the dual LMI.
    solver_report : dict
        As in :class:`FastFeedbackDesign`.
    state_labels, output_labels : tuple of str
        Names of the estimated states and of the outputs used.
    subsystem : str or None
        ``'slow'``, ``'fast'`` or None (a user system).

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> observer = smartbeam.design_slow_observer(model, decay_rate=40.0)
    >>> bool(max(observer.error_poles.real) <= -40.0 * (1 - 1e-6))
    True
    """

    gain: np.ndarray
    error_poles: np.ndarray
    achieved: dict
    requirements: dict
    X: np.ndarray
    Y: np.ndarray
    solver_report: dict
    state_labels: tuple
    output_labels: tuple
    subsystem: str | None = None

    def to_dict(self):
        """JSON-ready dict of the design (``type`` 'ObserverDesign'; conventions of
        :mod:`smartbeam._json`)."""
        return encode_result("ObserverDesign", {
            "gain": self.gain, "error_poles": self.error_poles, "achieved": self.achieved,
            "requirements": self.requirements, "X": self.X, "Y": self.Y,
            "solver_report": self.solver_report, "state_labels": list(self.state_labels),
            "output_labels": list(self.output_labels), "subsystem": self.subsystem,
        })

    @classmethod
    def from_dict(cls, data, *, source="data"):
        """Inverse of :meth:`to_dict` (also reads the version-1 layout).

        Raises
        ------
        smartbeam.exceptions.FileFormatError
            If ``data`` is not an ObserverDesign dict or lacks a field (named);
            ``source`` names the data in the message.
        """
        f = ResultFields(data, "ObserverDesign", source)
        subsystem = f.value("subsystem", None)
        return cls(
            gain=f.array("gain"), error_poles=f.array("error_poles"),
            achieved=f.mapping("achieved"), requirements=f.mapping("requirements"),
            X=f.array("X"), Y=f.array("Y"), solver_report=f.mapping("solver_report"),
            state_labels=f.labels("state_labels"), output_labels=f.labels("output_labels"),
            subsystem=None if subsystem is None else str(subsystem),
        )


def _observer_system(system_or_model, output):
    """-> (StateSpace, output row indices, subsystem name)."""
    if isinstance(system_or_model, control.StateSpace):
        sys, subsystem = system_or_model, None
    elif hasattr(system_or_model, "fast") and hasattr(system_or_model, "slow"):
        if output == "theta":
            sys, subsystem = system_or_model.slow, "slow"
        elif output == "v_ps":
            sys, subsystem = system_or_model.fast, "fast"
        else:
            raise ValueError("with a split model, output must be 'theta' (slow observer) or "
                             f"'v_ps' (fast observer), got {output!r}")
    else:
        raise InputTypeError("system_or_model must be a control.StateSpace or the result of "
                             f"smartbeam.split, got {type(system_or_model).__name__}")
    labels = list(sys.output_labels)
    if output is None:
        rows = list(range(len(labels)))
    else:
        names = [output] if isinstance(output, (str, int, np.integer)) else list(output)
        rows = []
        for o in names:
            if isinstance(o, (int, np.integer)) and 0 <= o < len(labels):
                rows.append(int(o))
            elif isinstance(o, str) and o in labels:
                rows.append(labels.index(o))
            else:
                raise ValueError(f"output {o!r} is not an output of the system {labels}")
    return sys, rows, subsystem


class ObserverEngines:
    """The LMI engines of the last observer designs, re-used by the next ones.

    An engine (``smartbeam.design.lmi.RegionEngine`` or
    ``smartbeam.design.extended_lmi.VertexRegionEngine``) holds the scaled
    coordinates of one observed system and the cvxpy problems built for it; its
    numbers (decay rate, damping, disc radius, gain bound, margins) are cvxpy
    Parameters. The engines are kept by the exact bytes of the state matrix, the
    output rows, the box's models and the engine kind, and by the time scale of the
    scaled problem (which for a rigid body, all of whose eigenvalues are zero, is the
    decay rate asked for). The ``maxsize`` engines used last are kept: an engine holds
    about 0.5 MB for a nominal observer and up to about 20 MB for one Lyapunov matrix
    per vertex of a 16-vertex box (its compiled problem), so the default of 16 covers
    one automatic-design search (per design-model mode count the nominal, common and
    vertex engines, and the slow observer's decay rates) within a few hundred MB.

    Parameters
    ----------
    maxsize : int, optional
        Number of engines kept (default 16), >= 0 (0: every design builds its own).

    Attributes
    ----------
    hits, misses : int
        Designs that re-used an engine / that built one.

    Examples
    --------
    >>> engines = ObserverEngines(maxsize=4)
    >>> a, c = np.array([[0.0, 1.0], [-4.0, -0.1]]), np.array([[1.0, 0.0]])
    >>> first, _ = engines.get(RegionEngine, a, c, 5.0, ())
    >>> engines.get(RegionEngine, a, c, 8.0, ())[0] is first, engines.hits, len(engines)
    (True, 1, 1)
    """

    def __init__(self, maxsize=16):
        self.maxsize = _validate.integer("maxsize", maxsize, low=0)
        self._engines = collections.OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def _key(engine_class, a, c, omega_hint, models):
        def raw(m):
            m = np.ascontiguousarray(m, dtype=float)
            return m.shape, m.tobytes()
        return (engine_class, time_scale(a, omega_hint), raw(a), raw(c),
                tuple((raw(ai), raw(ci)) for ai, ci in models))

    def get(self, engine_class, a, c, omega_hint, models):
        """The engine ``engine_class.for_observer(a, c, omega_hint, models)``, built once.

        Returns
        -------
        engine : RegionEngine
            A kept engine of the same system, or a new one (then kept).
        lock : threading.Lock
            Held while designing with the engine (threads may share it).
        """
        key = self._key(engine_class, a, c, omega_hint, models)
        with self._lock:
            kept = self._engines.get(key)
            if kept is not None:
                self._engines.move_to_end(key)
                self.hits += 1
                return kept
            self.misses += 1
        kept = (engine_class.for_observer(a, c, omega_hint=omega_hint, models=models),
                threading.Lock())
        if self.maxsize:
            with self._lock:
                kept = self._engines.setdefault(key, kept)
                self._engines.move_to_end(key)
                while len(self._engines) > self.maxsize:
                    self._engines.popitem(last=False)
        return kept

    def clear(self):
        """Forget every engine (and reset ``hits`` and ``misses``)."""
        with self._lock:
            self._engines.clear()
            self.hits = self.misses = 0

    def __len__(self):
        return len(self._engines)


#: The engines that :func:`design_observer_gains` re-uses (:class:`ObserverEngines`).
OBSERVER_ENGINES = ObserverEngines()


def design_observer_gains(system_or_model, *, decay_rate, min_damping=None, max_frequency=None,
                          output=None, max_gain=None, objective="min_gain", solver="CLARABEL",
                          uncertainty=None, lyapunov="common"):
    """Observer gain L by the dual LMIs: the error dynamics ``A - L C`` meet a pole region.

    Parameters
    ----------
    system_or_model : control.StateSpace or TwoTimeScaleModel
        The system whose states are estimated; with a split model, ``output``
        picks the subsystem (``'theta'``: slow, ``'v_ps'``: fast).
    decay_rate : float
        Minimum decay rate of the estimation error [1/s], > 0.
    min_damping : float, optional
        Minimum damping ratio of the error poles, 0 < zeta < 1.
    max_frequency : float, optional
        Maximum |pole| of the error dynamics [rad/s], > decay_rate.
    output : str, int or list, optional
        Measured output(s) (names or indices); default all outputs.
    max_gain : float, optional
        Bound on ``||L||_2``.
    objective : {'min_gain', 'max_decay', 'feasibility'}, optional
        As in :func:`design_fast_feedback` (no voltage objective).
    solver : {'CLARABEL', 'SCS'}, optional
        Conic solver.
    uncertainty : mapping, UncertaintyBox or RobustPolytope, optional
        With a split model: one gain for every arm of a box of plant parameters
        (:mod:`smartbeam.design.robust`). For the fast observer the error dynamics
        ``A_i - L C_i`` of the nominal and every vertex model (in the nominal
        coordinates) meet the region with a common Lyapunov matrix; ``achieved``
        holds the worst metrics over them (the nominal's under
        ``achieved['nominal']``). The slow observer's rigid model ``(A, C)`` is the
        same for every arm (only its input gain 1/M_tt changes), so its gain is the
        nominal one. ``requirements['uncertainty']`` records the box.
    lyapunov : {'common', 'vertex'}, optional
        Only with ``uncertainty``: one Lyapunov matrix for the error dynamics of every
        model (``'common'``, the default) or one per model with a common slack
        (``'vertex'``: the extended LMIs of :mod:`smartbeam.design.extended_lmi` on the
        dual problem ``(A_i', C_i')``, less conservative; decay rate, damping cone, disc
        and ``max_gain``; ``objective='min_gain'``, ``'feasibility'`` or
        ``'max_decay'``). The slow observer has one model, so the choice changes
        nothing there. ``requirements['lyapunov']`` records it.

    Returns
    -------
    ObserverDesign

    Raises
    ------
    ValueError
        If an argument is out of range, ``uncertainty`` is given with a plain
        StateSpace, or ``lyapunov='vertex'`` without ``uncertainty``.
    DesignInfeasibleError
        If the region cannot be met (e.g. an unobservable mode outside it).

    See Also
    --------
    design_slow_observer, design_fast_observer

    Notes
    -----
    The LMI problem of a system is built once and re-solved with new numbers through
    cvxpy Parameters (:data:`OBSERVER_ENGINES`): designs that differ only in the
    region, the gain bound or the objective share it.

    Examples
    --------
    >>> import control
    >>> sys = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    >>> obs = design_observer_gains(sys, decay_rate=5.0, min_damping=0.7)
    >>> obs.achieved["decay_rate"] >= 5.0, obs.gain.shape
    (True, (2, 1))
    """
    objective = check_objective(objective, ("min_gain", "max_decay", "feasibility"))
    solver = check_solver(solver)
    decay_rate = positive("decay_rate", decay_rate, allow_none=False)
    spec = region_spec(decay_rate, min_damping, max_frequency)
    spec["max_gain"] = positive("max_gain", max_gain)
    lyapunov = check_lyapunov(lyapunov, uncertainty)
    sys, rows, subsystem = _observer_system(system_or_model, output)
    a = np.asarray(sys.A, dtype=float)
    c = np.asarray(sys.C, dtype=float)[rows]
    polytope, models = None, ()
    if uncertainty is not None:
        if subsystem is None:
            raise ValueError("uncertainty needs a split model (the box is applied to its arm), "
                             "not a plain StateSpace")
        polytope = robust_polytope(system_or_model, uncertainty)
        if subsystem == "fast":
            models = polytope.observer_pairs()
    engine_class = VertexRegionEngine if lyapunov == "vertex" and models else RegionEngine
    engine, lock = OBSERVER_ENGINES.get(engine_class, a, c, decay_rate, models)
    with lock:
        out, ach, report, spec = engine.design(spec, objective, solver, "observer")
        gain = engine.gain(out).T  # L = K_dual'
        x_phys = engine.physical_certificate(out)
    poles = np.linalg.eigvals(a - gain @ c)
    labels = list(sys.output_labels)
    requirements = dict(spec, objective=objective)
    if polytope is not None:
        requirements["uncertainty"] = polytope.box.to_dict()
        requirements["lyapunov"] = lyapunov
        if models:
            failing = check_interior(system_or_model, polytope, lambda m: m.A - gain @ m.C,
                                     spec)
            ach = dict(ach, n_models=polytope.n_models, interior_failures=len(failing))
    return ObserverDesign(
        gain=gain, error_poles=sort_poles(poles), achieved=ach,
        requirements=requirements, X=0.5 * (x_phys + x_phys.T),
        Y=-gain.T @ x_phys, solver_report=report, state_labels=tuple(sys.state_labels),
        output_labels=tuple(labels[r] for r in rows), subsystem=subsystem,
    )


#: The time-scale rule of the slow observer: its error poles at most this fraction of the
#: first flexible frequency (the same margin as a slow bandwidth in the split).
OBSERVER_TIME_SCALE_RATIO = 0.2


def check_observer_time_scale(poles, model, *, name="slow observer", stacklevel=2):
    """Warn if a slow observer's poles leave the slow time scale.

    The rule: every error pole ``|s| <= OBSERVER_TIME_SCALE_RATIO * w_1`` with ``w_1`` the
    first flexible (free-hub) frequency of the design model
    (``model.slowest_fast_frequency``). A faster slow observer responds to the flexible
    modes' reaction torque on the hub, which it treats as unknown input.

    Parameters
    ----------
    poles : array_like
        Error poles [1/s].
    model : TwoTimeScaleModel
    name : str, optional
        What the poles belong to (for the message).
    stacklevel : int, optional

    Returns
    -------
    float
        ``max |s| / w_1``.

    Warns
    -----
    ObserverTimeScaleWarning
        With the poles, the frequency and the limit.
    """
    poles = np.asarray(poles, dtype=complex).ravel()
    w1 = float(model.slowest_fast_frequency)
    ratio = float(np.max(np.abs(poles))) / w1 if poles.size else 0.0
    if ratio > OBSERVER_TIME_SCALE_RATIO:
        mags = ", ".join(f"{m:.3g}" for m in sorted(set(np.round(np.abs(poles), 6))))
        warnings.warn(
            f"{name} poles |s| = {mags} 1/s reach {ratio:.2f} times the first flexible "
            f"frequency {w1:.3g} rad/s, above the time-scale rule "
            f"{OBSERVER_TIME_SCALE_RATIO} ({OBSERVER_TIME_SCALE_RATIO * w1:.3g} 1/s): the "
            f"observer is not slow, it sees the flexible modes' reaction torque; lower its "
            f"decay rate (or accept it: see the theory page, observers)",
            ObserverTimeScaleWarning, stacklevel=stacklevel + 1)
    return ratio


def design_slow_observer(model, *, decay_rate, min_damping=None, max_frequency=None, **kwargs):
    """Linear part of the slow observer: theta_dot from theta (A = [[0, 1], [0, 0]], C = [1, 0]).

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split` (only its rigid model and its first
        flexible frequency, for the time-scale rule, are used).
    decay_rate : float
        Decay rate of the estimation error [1/s]; :func:`design_all` uses twice the
        sliding slope.
    min_damping, max_frequency : float, optional
        The rest of the error-pole region (see :func:`design_observer_gains`).
    **kwargs
        ``max_gain``, ``objective`` or ``solver``, passed on.

    Returns
    -------
    ObserverDesign
        ``gain`` has shape (2, 1): ``[l_theta, l_theta_dot]``.

    Warns
    -----
    ObserverTimeScaleWarning
        If the error poles break the time-scale rule (:func:`check_observer_time_scale`).

    See Also
    --------
    design_observer_gains : the LMIs.
    smartbeam.loop.super_twisting_observer : a second-order sliding-mode alternative.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> design_slow_observer(model, decay_rate=5.0, min_damping=0.7).gain.shape  # |s| < 0.2 w_1
    (2, 1)
    """
    result = design_observer_gains(model, decay_rate=decay_rate, min_damping=min_damping,
                                   max_frequency=max_frequency, output="theta", **kwargs)
    check_observer_time_scale(result.error_poles, model, name="slow observer (linear part)")
    return result


def design_fast_observer(model, *, decay_rate, min_damping=None, max_frequency=None, **kwargs):
    """Linear part of the fast observer: z_f and eps dz_f/dt from v_ps (model.fast A, C).

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`: its fast subsystem (eq. 10, states
        ``z_f`` and ``eps dz_f/dt``) and sensor row.
    decay_rate : float
        Decay rate of the estimation error in real time [1/s] (not in the fast time
        scale ``t / eps``); :func:`design_all` uses three times the fast loop's.
    min_damping, max_frequency : float, optional
        Minimum damping ratio and largest |s| of the error poles.
    **kwargs
        ``uncertainty`` (one gain for a box of arms, as in
        :func:`design_fast_feedback`), ``lyapunov`` (one Lyapunov matrix for the box
        or one per vertex model) and ``max_gain``, ``objective``, ``solver`` (see
        :func:`design_observer_gains`).

    Returns
    -------
    ObserverDesign
        ``gain`` has shape (2 n_modes, 1), in the order of ``model.fast``'s states.

    See Also
    --------
    design_observer_gains

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> design_fast_observer(model, decay_rate=5.0, min_damping=0.05).gain.shape
    (4, 1)
    """
    return design_observer_gains(model, decay_rate=decay_rate, min_damping=min_damping,
                                 max_frequency=max_frequency, output="v_ps", **kwargs)

