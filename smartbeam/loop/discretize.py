"""Zero-order-hold discretisation, through scipy (one place for every loop block)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["zoh"]


def zoh(a, b, dt):
    """Exact zero-order-hold discretisation of ``x' = A x + B u`` over ``dt``.

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n, m)
    dt : float
        Sample time [s].

    Returns
    -------
    Phi : ndarray, shape (n, n)
        ``expm(A dt)``.
    Gamma : ndarray, shape (n, m)
        ``int_0^dt expm(A s) ds B``.

    Examples
    --------
    >>> phi, gamma = zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.1)
    >>> phi.round(12).tolist(), gamma.round(12).ravel().tolist()
    ([[1.0, 0.1], [0.0, 1.0]], [0.005, 0.1])
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = a.shape[0], b.shape[1]
    # the exponential of the augmented matrix [[A, B], [0, 0]] dt, built and sliced as
    # scipy.signal.cont2discrete(method='zoh') does (the same numbers, without its
    # conversions of a whole state-space system on every call)
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    top = scipy.linalg.expm(dt * augmented)[:n, :]
    return top[:, :n], top[:, n:]
