"""Modules imported at their first use: python-control and matplotlib for the
package's own modules.

``import control`` costs about half a second more than the numpy and scipy.linalg that
smartbeam needs anyway (it imports scipy.signal, scipy.stats and matplotlib.pyplot), and
a Monte Carlo study on the batched engine never builds a python-control object;
matplotlib's figure module costs about a third of a second, and only the plot functions
need it. The package's modules therefore read them through :data:`control` and
:data:`mpl_figure` (and :data:`mpl`), stand-ins that import the module at the first
attribute read (``control.ss``, ``mpl_figure.Figure``...) and from then on hand out its
attributes: every object a user gets is the library's own. (The command line imports
matplotlib before a study's process pool forks its workers, which draw the figures.)

:func:`is_loaded` says whether python-control is imported (no value can be one of its
systems before).
"""

from __future__ import annotations

import importlib
import sys
import types

__all__ = ["LazyModule", "control", "is_loaded", "mpl", "mpl_figure"]


class LazyModule(types.ModuleType):
    """A stand-in for the module ``name``: the first attribute read imports it, every
    read returns the module's attribute of that name (the module's current value).

    Parameters
    ----------
    name : str
        The module's import name.

    Examples
    --------
    >>> math_ = LazyModule("math")
    >>> import math
    >>> math_.pi is math.pi and math_.sqrt is math.sqrt
    True
    """

    def __getattr__(self, attr):
        if attr.startswith("__") and attr.endswith("__"):  # introspection (doctest, copy,
            raise AttributeError(attr)  # pickle, inspect): no import for these
        return getattr(importlib.import_module(self.__name__), attr)

    def __dir__(self):
        return dir(importlib.import_module(self.__name__))

    def __repr__(self):
        state = "imported" if self.__name__ in sys.modules else "not imported yet"
        return f"<lazy module {self.__name__!r} ({state})>"


#: python-control, imported at the first attribute read.
control = LazyModule("control")

#: matplotlib and its figure module, imported at the first attribute read.
mpl = LazyModule("matplotlib")
mpl_figure = LazyModule("matplotlib.figure")


def is_loaded(name="control"):
    """Whether the module ``name`` (default python-control) has been imported."""
    return name in sys.modules
