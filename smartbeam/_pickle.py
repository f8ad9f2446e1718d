"""State-space systems as plain data, and pickling of objects that hold python-control
systems.

:class:`StateSpaceData` is a system's matrices, sample time and signal names: what the
package's own numerical code reads of a linear model (a loop's plant, a study's runs),
without python-control, which is imported only when :meth:`StateSpaceData.system` builds
the ``control.StateSpace`` a user gets.

A ``control.StateSpace`` keeps lambdas of its own, so the standard pickler (the one of a
process pool) refuses it. Objects of smartbeam that hold state-space systems (the
two-time-scale model's subsystems, a compensator loop's compensator) derive from
:class:`PicklesSystems`: their pickled state carries each system as its
:class:`StateSpaceData`, and unpickling builds the same system again (the same numbers,
to the last bit); a system the class builds at its first read (a
:func:`functools.cached_property`) is left out and built again when it is read.
"""

from __future__ import annotations

import functools

import numpy as np

from ._lazy import control, is_loaded

__all__ = ["PicklesSystems", "StateSpaceData"]


class StateSpaceData:
    """The content of a ``control.StateSpace``: matrices, ``dt``, signal names.

    Parameters
    ----------
    system : control.StateSpace, optional
        The system to take apart; or give the parts to :meth:`from_parts`.

    Attributes
    ----------
    matrices : tuple of ndarray
        ``(A, B, C, D)``, float arrays (also as :attr:`A`, :attr:`B`, :attr:`C`,
        :attr:`D`).
    dt : float, True or None
        Sample time as python-control takes it (0 for continuous time).
    labels : tuple of list of str
        ``(inputs, outputs, states)``.
    name : str or None

    Examples
    --------
    >>> import pickle
    >>> sys = control.ss([[-1.0]], [[2.0]], [[3.0]], [[0.5]], inputs="u", outputs="y",
    ...                  states="x", name="g")
    >>> back = pickle.loads(pickle.dumps(StateSpaceData(sys))).system()
    >>> back.name, back.input_labels, float(back.dcgain())
    ('g', ['u'], 6.5)
    >>> data = StateSpaceData.from_parts([[-1.0]], [[2.0]], [[3.0]], [[0.5]], inputs=["u"],
    ...                                  outputs=["y"], states=["x"], name="g")
    >>> data.nstates, data.find_output("y"), data.find_output("z")
    (1, 0, None)
    """

    def __init__(self, system=None):
        if system is None:  # from_parts fills the fields
            return
        self.matrices = tuple(np.array(m, dtype=float) for m in
                              (system.A, system.B, system.C, system.D))
        self.dt = system.dt
        self.labels = (list(system.input_labels), list(system.output_labels),
                       list(system.state_labels))
        self.name = system.name

    @classmethod
    def from_parts(cls, a, b, c, d, dt=0, *, inputs, outputs, states, name=None):
        """The data of ``control.ss(a, b, c, d, dt, inputs=..., outputs=..., states=...,
        name=...)``, without building the system.

        Parameters
        ----------
        a, b, c, d : array_like
            The matrices (2-D, of consistent shapes).
        dt : float, optional
            Sample time (default 0: continuous time).
        inputs, outputs, states : list of str
            The signal names (one per column of ``b``, row of ``c``, row of ``a``).
        name : str, optional

        Returns
        -------
        StateSpaceData
        """
        data = cls()
        data.matrices = tuple(np.array(m, dtype=float) for m in (a, b, c, d))
        data.dt = dt
        data.labels = (list(inputs), list(outputs), list(states))
        data.name = name
        n = data.matrices[0].shape[0]
        shapes = [m.shape for m in data.matrices]
        if not (shapes[0] == (n, n) and shapes[1][0] == n and shapes[2][1] == n
                and shapes[3] == (shapes[2][0], shapes[1][1])):
            raise ValueError(f"inconsistent state-space shapes A {shapes[0]}, B {shapes[1]}, "
                             f"C {shapes[2]}, D {shapes[3]}")
        if (len(data.labels[0]), len(data.labels[1]), len(data.labels[2])) != \
                (shapes[1][1], shapes[2][0], n):
            raise ValueError("one name per input, output and state")
        return data

    A = property(lambda self: self.matrices[0], doc="The state matrix.")
    B = property(lambda self: self.matrices[1], doc="The input matrix.")
    C = property(lambda self: self.matrices[2], doc="The output matrix.")
    D = property(lambda self: self.matrices[3], doc="The feedthrough matrix.")
    nstates = property(lambda self: self.matrices[0].shape[0], doc="Number of states.")
    ninputs = property(lambda self: self.matrices[1].shape[1], doc="Number of inputs.")
    noutputs = property(lambda self: self.matrices[2].shape[0], doc="Number of outputs.")
    input_labels = property(lambda self: self.labels[0], doc="Input names.")
    output_labels = property(lambda self: self.labels[1], doc="Output names.")
    state_labels = property(lambda self: self.labels[2], doc="State names.")

    def find_input(self, name):
        """Index of the input ``name``, or None (as ``control.StateSpace.find_input``)."""
        inputs = self.labels[0]
        return inputs.index(name) if name in inputs else None

    def find_output(self, name):
        """Index of the output ``name``, or None (as ``control.StateSpace.find_output``)."""
        outputs = self.labels[1]
        return outputs.index(name) if name in outputs else None

    def system(self):
        """The ``control.StateSpace`` (built at the first call, then the same object;
        python-control treats systems as immutable)."""
        built = self.__dict__.get("_system")
        if built is None:
            inputs, outputs, states = self.labels
            built = control.ss(*self.matrices, self.dt, inputs=inputs, outputs=outputs,
                               states=states, name=self.name)
            self.__dict__["_system"] = built
        return built

    def __getstate__(self):
        # the fields only: not the built system (python-control's lambdas) nor the caches
        # that code keeps on the data (private names)
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_")}


class _PickledSystem(StateSpaceData):
    """A ``control.StateSpace`` attribute in a pickled state (built again on unpickling;
    a :class:`StateSpaceData` attribute stays data)."""


def _is_system(value):
    # nothing is a python-control system before python-control is imported
    return is_loaded() and isinstance(value, control.StateSpace)


class PicklesSystems:
    """Mixin: pickle the instance's ``control.StateSpace`` attributes as
    :class:`StateSpaceData` and rebuild them when unpickled; a system the class builds
    at its first read (a :func:`functools.cached_property` of the class) is left out
    and built again at its next read (the same numbers)."""

    def __getstate__(self):
        cls = type(self)
        state = {}
        for k, v in self.__dict__.items():
            if _is_system(v):
                if isinstance(getattr(cls, k, None), functools.cached_property):
                    continue
                v = _PickledSystem(v)
            state[k] = v
        return state

    def __setstate__(self, state):
        self.__dict__.update({k: v.system() if isinstance(v, _PickledSystem) else v
                              for k, v in state.items()})
