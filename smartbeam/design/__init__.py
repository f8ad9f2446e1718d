"""Stage 2, gain design: LMI fast feedback, observer gains, the sliding surface, output-
feedback compensators and the design set that gathers them."""

from .compensators import *  # noqa: F403
from .compensators import __all__ as _compensators
from .core import *  # noqa: F403
from .core import __all__ as _core

__all__ = [*_core, *_compensators]
