"""Stage 3, the closed loop: control laws, observers, the sampled-data loops, the batched
kernel, response metrics, disturbances and controller export."""

from .base import *  # noqa: F403
from .base import __all__ as _base
from .batch import *  # noqa: F403
from .batch import __all__ as _batch
from .certify import *  # noqa: F403
from .certify import __all__ as _certify
from .compensator import *  # noqa: F403
from .compensator import __all__ as _compensator
from .composite import *  # noqa: F403
from .composite import __all__ as _composite
from .discretize import *  # noqa: F403
from .discretize import __all__ as _discretize
from .disturbances import *  # noqa: F403  # noqa: F403
from .disturbances import __all__ as _disturbances
from .export import *  # noqa: F403
from .export import __all__ as _export
from .factory import *  # noqa: F403
from .factory import __all__ as _factory
from .laws import *  # noqa: F403
from .laws import __all__ as _laws
from .maneuver import *  # noqa: F403
from .maneuver import __all__ as _maneuver
from .metrics import *  # noqa: F403
from .metrics import __all__ as _metrics
from .observers import *  # noqa: F403
from .observers import __all__ as _observers

__all__ = [*_laws, *_observers, *_discretize, *_disturbances, *_base, *_composite,
           *_compensator, *_factory, *_certify, *_maneuver, *_batch, *_metrics, *_export]
