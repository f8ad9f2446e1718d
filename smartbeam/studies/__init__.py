"""Stage 4, studies: Monte Carlo and sweeps, the controller comparison and the
sliding-mode claim study."""

from .comparison import *  # noqa: F403
from .comparison import __all__ as _comparison
from .montecarlo import *  # noqa: F403
from .montecarlo import __all__ as _montecarlo

__all__ = [*_montecarlo, *_comparison]
