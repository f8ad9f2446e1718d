"""Pickling of objects that hold python-control systems.

A ``control.StateSpace`` keeps lambdas of its own, so the standard pickler (the one of a
process pool) refuses it. Objects of smartbeam that hold state-space systems (the arm's
cached linear system, the two-time-scale model's subsystems, a compensator loop's
compensator) derive from :class:`PicklesSystems`: their pickled state carries each system
as its matrices, sample time and signal names, and unpickling builds the same system
again (the same numbers, to the last bit).
"""

from __future__ import annotations

import control
import numpy as np

__all__ = ["PicklesSystems", "StateSpaceData"]


class StateSpaceData:
    """The picklable content of a ``control.StateSpace``: matrices, ``dt``, names.

    Parameters
    ----------
    system : control.StateSpace

    Examples
    --------
    >>> import pickle
    >>> sys = control.ss([[-1.0]], [[2.0]], [[3.0]], [[0.5]], inputs="u", outputs="y",
    ...                  states="x", name="g")
    >>> back = pickle.loads(pickle.dumps(StateSpaceData(sys))).system()
    >>> back.name, back.input_labels, float(back.dcgain())
    ('g', ['u'], 6.5)
    """

    def __init__(self, system):
        self.matrices = tuple(np.array(m, dtype=float) for m in
                              (system.A, system.B, system.C, system.D))
        self.dt = system.dt
        self.labels = (list(system.input_labels), list(system.output_labels),
                       list(system.state_labels))
        self.name = system.name

    def system(self):
        """The ``control.StateSpace`` again."""
        inputs, outputs, states = self.labels
        return control.ss(*self.matrices, self.dt, inputs=inputs, outputs=outputs,
                          states=states, name=self.name)


class PicklesSystems:
    """Mixin: pickle the instance's ``control.StateSpace`` attributes as
    :class:`StateSpaceData` and rebuild them when unpickled."""

    def __getstate__(self):
        return {k: StateSpaceData(v) if isinstance(v, control.StateSpace) else v
                for k, v in self.__dict__.items()}

    def __setstate__(self, state):
        self.__dict__.update({k: v.system() if isinstance(v, StateSpaceData) else v
                              for k, v in state.items()})
