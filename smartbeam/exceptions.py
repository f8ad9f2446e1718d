"""Exceptions and warnings raised by smartbeam.

Every numerical failure has a named exception whose message says what to change.
"""

__all__ = [
    "DesignInfeasibleError",
    "SeparationWarning",
    "SimulationDivergedError",
    "SmartbeamError",
    "SplitError",
]


class SmartbeamError(RuntimeError):
    """Base class of the numerical failures raised by smartbeam."""


class SplitError(SmartbeamError, ValueError):
    """The two-time-scale split does not hold for the given model or bandwidth."""


class DesignInfeasibleError(SmartbeamError):
    """An LMI gain specification cannot be met.

    Attributes
    ----------
    requirement : str or None
        The requirement that, once relaxed, makes the problem feasible (if found).
    status : str
        The solver status.
    relaxations : dict
        Each requirement whose relaxation alone makes the problem feasible,
        mapped to the value that does it.
    """

    def __init__(self, message, requirement=None, status=None, relaxations=None):
        super().__init__(message)
        self.requirement = requirement
        self.status = status
        self.relaxations = dict(relaxations or {})


class SimulationDivergedError(SmartbeamError):
    """A time-domain simulation left the range where its results mean anything.

    Attributes
    ----------
    time : float
        Simulation time [s] at which the divergence was detected.
    state : numpy.ndarray
        The plant state at that time.
    """

    def __init__(self, message, time=None, state=None):
        super().__init__(message)
        self.time = time
        self.state = state


class SeparationWarning(UserWarning):
    """A design relies on a time-scale split that does not clearly hold."""
