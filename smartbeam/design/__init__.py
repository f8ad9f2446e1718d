"""Stage 2, gain design: LMI fast feedback, observer gains, the sliding surface, output-
feedback compensators and the design set that gathers them.

One module per concept: :mod:`~smartbeam.design.lmi` (the LMI engine: scaling, cvxpy
problems, solvers, checks, infeasibility diagnosis),
:mod:`~smartbeam.design.extended_lmi` (its parameter-dependent Lyapunov matrices for
robust designs), :mod:`~smartbeam.design.fast_feedback`,
:mod:`~smartbeam.design.observer_gains`, :mod:`~smartbeam.design.super_twisting` (the
certified gains of the super-twisting observer), :mod:`~smartbeam.design.sliding_surface`,
:mod:`~smartbeam.design.compensators`, :mod:`~smartbeam.design.design_set`,
:mod:`~smartbeam.design.uncertainty` (the parameter box of the robust designs);
:mod:`~smartbeam.design.inputs` (argument checks) and
:mod:`~smartbeam.design.documents` (the JSON format) serve them.
"""

from . import (
    compensators,
    design_set,
    fast_feedback,
    observer_gains,
    sliding_surface,
    super_twisting,
    uncertainty,
)
from .compensators import *  # noqa: F403
from .design_set import *  # noqa: F403
from .extended_lmi import LYAPUNOV_MATRICES
from .fast_feedback import *  # noqa: F403
from .lmi import OBJECTIVES, SOLVERS
from .observer_gains import *  # noqa: F403
from .sliding_surface import *  # noqa: F403
from .super_twisting import *  # noqa: F403
from .uncertainty import *  # noqa: F403

__all__ = [
    "OBJECTIVES",
    "SOLVERS",
    "LYAPUNOV_MATRICES",
    *fast_feedback.__all__,
    *observer_gains.__all__,
    *sliding_surface.__all__,
    *super_twisting.__all__,
    *design_set.__all__,
    *compensators.__all__,
    *uncertainty.__all__,
]
