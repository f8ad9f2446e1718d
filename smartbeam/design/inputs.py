"""Design inputs: checked numbers, and the parts of a split model the designs read.

Every design function checks its arguments with these helpers (the package's one
validator, :mod:`smartbeam._validate`), so a bad value fails early with a message naming
the argument (``ValueError``; a string or a bool: ``InputTypeError``, also a
ValueError). They are public within :mod:`smartbeam.design` (the design modules share
them) but not part of the flat API.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _validate
from .._lazy import control
from ..exceptions import InputTypeError

__all__ = [
    "arm_limit",
    "fast_system",
    "input_column",
    "maneuver_acceleration",
    "quintic_peak_acceleration",
]

#: Peak of the quintic profile's normalised acceleration, max |s''(t)| t_f^2 /
#: (theta_f - theta_0) = 10 / sqrt(3) (paper eq. 16).
_QUINTIC_PEAK = 10.0 / math.sqrt(3.0)


# ---------------------------------------------------------------------- validation
# The checks are the package's one validator (smartbeam._validate); these names stay here
# for the design modules that import them.
positive = _validate.positive
nonnegative = _validate.nonnegative
damping_ratio = _validate.damping_ratio


# ------------------------------------------------------------------ model access
def fast_system(model):
    """The fast subsystem (``control.StateSpace``) of a split model.

    Raises
    ------
    ValueError
        If ``model`` has no ``fast`` state-space attribute (not from ``smartbeam.split``).
    """
    fast = getattr(model, "fast", None)
    if not isinstance(fast, control.StateSpace):
        raise InputTypeError(
            "model must be the result of smartbeam.split(arm) (with a control.StateSpace "
            f"'fast' attribute), got {type(model).__name__}"
        )
    return fast


def input_column(sys, name):
    """Column of ``sys.B`` of the input called ``name``, shape (n_states, 1)."""
    idx = sys.find_input(name)
    if idx is None:
        raise ValueError(f"the fast model has no input {name!r} (inputs: {sys.input_labels})")
    return np.asarray(sys.B, dtype=float)[:, [idx]]


def arm_limit(model, field):
    """A limit of the model's arm parameters (``voltage_limit``, ``torque_limit``) or None."""
    params = getattr(getattr(model, "arm", None), "params", None)
    value = getattr(params, field, None)
    return None if value is None else float(value)


# ---------------------------------------------------------------------- maneuver
def quintic_peak_acceleration(theta_f, t_f, theta_0=0.0):
    """Peak |acceleration| of the quintic rest-to-rest profile of paper eq. (16) [rad/s^2].

    The default maneuver bound of the designs (the fast loop's initial set, the sliding
    surface's reference acceleration): ``10 / sqrt(3) |theta_f - theta_0| / t_f^2``.
    """
    return _QUINTIC_PEAK * abs(theta_f - theta_0) / t_f**2


def maneuver_acceleration(trajectory):
    """The peak |theta_d''| of a maneuver [rad/s^2]: a
    :class:`~smartbeam.QuinticTrajectory`'s ``peak_acceleration``.

    Raises
    ------
    ValueError
        If ``trajectory`` has no finite ``peak_acceleration`` >= 0.
    """
    value = getattr(trajectory, "peak_acceleration", None)
    if value is None:
        raise InputTypeError(f"trajectory must be a QuinticTrajectory (with a peak_acceleration), "
                             f"got {type(trajectory).__name__}")
    return nonnegative("trajectory.peak_acceleration", value)
