"""The paper's case and its figures. General code never imports this package."""

from .figures import *  # noqa: F403
from .figures import __all__ as _figures
from .paper import *  # noqa: F403
from .paper import __all__ as _paper

__all__ = [*_paper, *_figures]
