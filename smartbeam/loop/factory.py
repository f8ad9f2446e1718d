"""Loops from designs: :func:`build_loop` closes any :class:`~smartbeam.design.DesignSet`
around a validation plant."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import _validate
from ..design import DesignSet
from ..exceptions import InputTypeError
from ..gains import CompositeController
from ..model.arm import FlexibleArm
from ..model.parameters import ArmParameters
from ..model.shapes import MAX_MODES
from ..model.timescale import split
from .certify import check_loop
from .composite import CompositeLoop
from .layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE
from .observers import fast_observer, slow_observer

__all__ = ["build_loop", "design_model"]


def design_model(design, params):
    """The two-time-scale model a design was made for, rebuilt from ``params``.

    Parameters
    ----------
    design : DesignSet
    params : ArmParameters
        The design (nominal) arm.

    Returns
    -------
    TwoTimeScaleModel
        ``split(FlexibleArm(params, n))`` with the design's own mode count ``n``.

    Raises
    ------
    ValueError
        If the design was made for another arm: its recorded ``epsilon`` (the
        slowest flexible time constant) or its sliding-mode inertia differs from the
        rebuilt model's.
    """
    n_modes = int(design.fast_feedback.n_modes)
    model = split(FlexibleArm(params, n_modes))
    eps = design.metadata.epsilon
    if eps is not None and math.isfinite(eps) and not math.isclose(eps, model.epsilon,
                                                                    rel_tol=1e-6):
        raise ValueError(
            f"design was made for another arm: its epsilon is {eps:.6g} s, the {n_modes}-mode "
            f"model of params has {model.epsilon:.6g} s; pass the design's own params"
        )
    inertia = getattr(design.sliding_mode, "inertia", None)
    if inertia is not None and math.isfinite(inertia) and not math.isclose(
            inertia, model.slow_inertia, rel_tol=1e-6):
        raise ValueError(
            f"design was made for another arm: its sliding-mode inertia is {inertia:.6g} "
            f"kg m^2, params give M_tt = {model.slow_inertia:.6g} kg m^2; pass the design's "
            "own params"
        )
    return model


def build_loop(design, params=None, *, plant_modes=DEFAULT_PLANT_MODES, plant_params=None,
               sample_rate=DEFAULT_SAMPLE_RATE, pzt=True, certify="raise",
               quasi_steady_torque=None, load_compensation=None):
    """Close the loop of a design around a validation plant.

    Parameters
    ----------
    design : DesignSet
        Gains from :func:`smartbeam.design_all` (any number of design modes: the
        loop uses the design's own mode count and model).
    params : ArmParameters, optional
        The arm the design was made for (default :meth:`ArmParameters.paper`).
    plant_modes : int, optional
        Modes of the validation plant (default 10; at least the design's).
    plant_params : ArmParameters, optional
        Parameters of the plant if they differ from ``params`` (robustness studies).
    sample_rate : float, optional
        Controller and observer rate [Hz] (default 10 kHz). The design's requirements'
        ``computation_delay`` [s] is simulated as that fraction of a sample (at most one).
    pzt : bool, optional
        False for the motor-only loop (``v_pa = 0``; the fast observer still runs).
    certify : {'raise', 'warn', 'off'}, optional
        Check the loop linearised inside its boundary layers on the validation plant
        (:func:`~smartbeam.loop.certify.certify_loop`): 'raise' (default) raises
        :class:`UnstableLoopError` for an unstable loop and warns
        (:class:`MarginalLoopWarning`) for one slower than the threshold; 'warn' only
        warns; 'off' skips the check.
    quasi_steady_torque : {'estimated', 'commanded'}, optional
        The torque the quasi-steady deflection and the fast observer follow
        (:data:`~smartbeam.loop.QUASI_STEADY_TORQUES`; default 'estimated', 'commanded'
        is the paper's structure).
    load_compensation : bool or LoadCompensationDesign, optional
        The slow law's hub-load compensation (:class:`~smartbeam.loop.CompositeLoop`).
        Default: the design's (``design.metadata.load_compensation``, which
        :func:`~smartbeam.design_all` fills: the hub settles on the target under a
        constant load), none for a design that records none (a file of an earlier
        release) or with ``quasi_steady_torque='commanded'``. The certificate is of the
        loop with it.

    Returns
    -------
    CompositeLoop
        Its ``certificate`` attribute holds the :class:`LoopCertificate` (None with
        ``certify='off'``).

    Raises
    ------
    ValueError
        If the design does not belong to ``params`` or the plant has fewer modes
        than the design.
    UnstableLoopError
        If the loop is unstable on the validation plant (``certify='raise'``).

    See Also
    --------
    smartbeam.design_all, smartbeam.paper_loop

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, build_loop, design_all, split
    >>> params = ArmParameters.paper()
    >>> gains = design_all(split(FlexibleArm(params, 2)), decay_rate=2.0, min_damping=0.05,
    ...                    bandwidth=6.0)
    >>> loop = build_loop(gains, params, plant_modes=6)
    >>> loop.model.n_modes, loop.plant.n_modes
    (2, 6)
    """
    if not isinstance(design, DesignSet):
        raise InputTypeError(f"design must be a DesignSet (smartbeam.design_all or "
                             f"DesignSet.from_file), got {type(design).__name__}")
    params = ArmParameters.paper() if params is None else params
    if not isinstance(params, ArmParameters):
        raise InputTypeError(f"params must be an ArmParameters, got {type(params).__name__}")
    pzt = _validate.boolean("pzt", pzt)
    model = design_model(design, params)
    plant_modes = _validate.integer(f"plant_modes (at least the design's {model.n_modes} "
                                    "modes)", plant_modes, low=model.n_modes,
                                    high=MAX_MODES)
    plant = FlexibleArm(params if plant_params is None else plant_params, int(plant_modes))
    # the design results are the laws the loop runs; only the arm's limits are set here
    slow = dataclasses.replace(design.sliding_mode, inertia=model.slow_inertia,
                               torque_limit=params.torque_limit)
    fast = dataclasses.replace(design.fast_feedback, quasi_steady_gain=model.quasi_steady_gain,
                               voltage_limit=params.voltage_limit) if pzt else None
    # the observers' boundary layers: the design's requirements (what its sensors allow),
    # else the observers' defaults
    req = design.requirements
    # the requirements' computation delay [s], as the loop's fraction of a sample
    delay = 0.0 if req is None else float(req.computation_delay) * float(sample_rate)
    if delay > 1.0 + 1e-9:
        raise ValueError(f"the design's computation_delay {req.computation_delay:.4g} s is "
                         f"more than one sample at sample_rate {sample_rate:g} Hz; lower the "
                         f"rate to at most {1.0 / req.computation_delay:.4g} Hz, or design "
                         "with a shorter delay")
    delay = 1 if delay > 1.0 - 1e-9 else (0 if delay == 0.0 else delay)
    slow_kw = {} if req is None or req.slow_observer_boundary is None else \
        {"boundary": req.slow_observer_boundary}
    fast_kw = {} if req is None or req.fast_observer_boundary is None else \
        {"boundary": req.fast_observer_boundary}
    loop = CompositeLoop(
        plant, model, CompositeController(slow, fast),
        slow_observer(model, np.ravel(design.slow_observer.gain), **slow_kw),
        fast_observer(model, np.ravel(design.fast_observer.gain), **fast_kw),
        sample_rate=sample_rate, quasi_steady_torque=quasi_steady_torque,
        delay_samples=delay,
        load_compensation=_load_compensation(design, load_compensation, quasi_steady_torque),
    )
    loop.certificate = check_loop(loop, certify=certify, stacklevel=2)
    return loop


def _load_compensation(design, given, quasi_steady_torque):
    """The compensation build_loop runs: the one given, else the design's record (none
    with the paper's structure, or when the design records none)."""
    if given is not None:
        return given
    if quasi_steady_torque == "commanded":
        return False
    return design.metadata.load_compensation or False
