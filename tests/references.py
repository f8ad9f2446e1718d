"""Independent reference computations for the accuracy tests of the arm model.

Nothing here imports :mod:`smartbeam`: every number is recomputed from first principles so that
the tests compare two independent implementations.

Contents
--------
* Exact transcendental solutions of the uniform Euler-Bernoulli beam: clamped-free roots and the
  roots of the beam clamped to a free rotating hub,
  ``eta lam^3 (1 + cos lam cosh lam) = cos lam sinh lam - sin lam cosh lam``.
* A Hermite-cubic finite-element model of the whole arm written in *absolute* coordinates
  (nodal DOFs ``y`` and ``y'``; at the root ``y = 0`` and ``y' = theta`` is the hub rotation, which
  carries the hub inertia; the tip mass is lumped at the last node), with consistent mass
  matrices, nodes at every patch edge and piecewise-constant section properties computed from
  the layer stack. Frequencies are refined by mesh halving and Richardson extrapolation
  (Hermite-cubic eigenvalue error ~ h^4).
* The analytic static response to the piezo actuator with the hub locked (tip deflection and
  open-circuit sensor voltage per volt).

Units are SI throughout; frequencies are returned in Hz.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from scipy.optimize import brentq

__all__ = [
    "PAPER",
    "ArmSpec",
    "Patch",
    "Section",
    "clamped_free_roots",
    "converged_frequencies",
    "fe_frequencies",
    "fe_matrices",
    "fe_static_tip_per_volt",
    "free_hub_roots",
    "pinned_free_roots",
    "root_to_frequency",
    "sections",
    "spec_from_parameters",
    "static_sensor_per_volt",
    "static_tip_per_volt",
    "uniform_beam_frequencies",
]

_XTOL = 1e-13


# --------------------------------------------------------------------------------------------
# Exact uniform-beam solutions
# --------------------------------------------------------------------------------------------
def _cf(lam: float) -> float:
    """(1 + cos cosh) / cosh: zero at the clamped-free roots, bounded for large lam."""
    return 1.0 / math.cosh(lam) + math.cos(lam)


def _pf(lam: float) -> float:
    """(cos sinh - sin cosh) / cosh: zero at the pinned-free (free-hub, eta = 0) roots."""
    return math.cos(lam) * math.tanh(lam) - math.sin(lam)


def clamped_free_roots(n: int) -> np.ndarray:
    """First ``n`` roots of ``1 + cos(lam) cosh(lam) = 0`` (lam = 1.8751, 4.6941, ...).

    Root k (1-based) is the only zero of ``sech + cos`` in ``[(k-1) pi, k pi]``.
    """
    out = np.empty(n)
    for k in range(1, n + 1):
        a = max((k - 1) * math.pi, 1e-3)
        out[k - 1] = brentq(_cf, a, k * math.pi, xtol=_XTOL, rtol=4 * np.finfo(float).eps)
    return out


def pinned_free_roots(n: int) -> np.ndarray:
    """First ``n`` non-zero roots of ``tan(lam) = tanh(lam)`` (3.9266, 7.0686, ...).

    Root k is the only zero of ``cos tanh - sin`` in ``[k pi, k pi + pi/2]``.
    """
    out = np.empty(n)
    for k in range(1, n + 1):
        out[k - 1] = brentq(
            _pf, k * math.pi, k * math.pi + 0.5 * math.pi, xtol=_XTOL,
            rtol=4 * np.finfo(float).eps,
        )
    return out


def free_hub_roots(eta: float, n: int) -> np.ndarray:
    """First ``n`` flexible roots of the uniform beam clamped to a free hub.

    Solves ``eta lam^3 (1 + cos cosh) = cos sinh - sin cosh`` (divided by ``cosh``) with
    ``eta = I_h / (rho A L^3)``. The rigid root ``lam = 0`` is excluded. Root k lies between the
    k-th clamped-free root (``eta -> inf``) and the k-th pinned-free root (``eta -> 0``).
    """
    if eta < 0:
        raise ValueError("eta must be >= 0")
    cf = clamped_free_roots(n)
    pf = pinned_free_roots(n)
    if eta == 0:
        return pf
    if math.isinf(eta):
        return cf

    # Same roots, two scalings: divided by cosh (small eta) or by eta lam^3 cosh (large eta),
    # so that the root end of the bracket is evaluated without amplifying round-off.
    if eta < 1.0:
        def g(lam: float) -> float:
            return eta * lam**3 * _cf(lam) - _pf(lam)
    else:
        def g(lam: float) -> float:
            return _cf(lam) - _pf(lam) / (eta * lam**3)

    out = np.empty(n)
    for k in range(n):
        a, b = cf[k], pf[k]
        ga, gb = g(a), g(b)
        if ga * gb < 0:
            out[k] = brentq(g, a, b, xtol=_XTOL, rtol=4 * np.finfo(float).eps)
        elif abs(ga) <= abs(gb) and abs(ga) < 1e-13:
            out[k] = a  # root indistinguishable from the clamped-free one (eta huge)
        elif abs(gb) < 1e-13:
            out[k] = b  # root indistinguishable from the pinned-free one (eta tiny)
        else:  # pragma: no cover - would be a bracketing bug
            raise RuntimeError(f"root {k + 1} not bracketed for eta={eta}")
    return out


def root_to_frequency(lam, length: float, EI: float, rhoA: float) -> np.ndarray:
    """``f = lam^2 / (2 pi L^2) sqrt(EI / (rho A))`` in Hz."""
    lam = np.asarray(lam, dtype=float)
    return lam**2 / (2 * math.pi * length**2) * math.sqrt(EI / rhoA)


def uniform_beam_frequencies(
    length: float, EI: float, rhoA: float, n: int, hub_inertia: float | None = None
) -> np.ndarray:
    """Exact frequencies [Hz] of a uniform beam, hub locked (``hub_inertia=None``) or free."""
    if hub_inertia is None:
        lam = clamped_free_roots(n)
    else:
        lam = free_hub_roots(hub_inertia / (rhoA * length**3), n)
    return root_to_frequency(lam, length, EI, rhoA)


# --------------------------------------------------------------------------------------------
# Arm description (independent of the library's classes)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Patch:
    start: float
    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float
    d31: float
    permittivity: float
    face: str  # 'top' | 'bottom'
    polarity: int = 1

    @property
    def end(self) -> float:
        return self.start + self.length

    @property
    def e31(self) -> float:
        return self.d31 * self.youngs_modulus

    @property
    def capacitance(self) -> float:
        return self.permittivity * self.width * self.length / self.thickness

    def centroid(self, beam_thickness: float) -> float:
        """Mid-plane height of the patch (beam mid-plane at y = 0)."""
        c = 0.5 * (beam_thickness + self.thickness)
        if self.face == "top":
            return c
        if self.face == "bottom":
            return -c
        raise ValueError(f"bad face {self.face!r}")


@dataclass(frozen=True)
class ArmSpec:
    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float
    hub_inertia: float
    tip_mass: float = 0.0
    actuator: Patch | None = None
    sensor: Patch | None = None
    patches: tuple = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(
            self, "patches", tuple(q for q in (self.actuator, self.sensor) if q is not None)
        )

    @property
    def beam_rhoA(self) -> float:
        return self.density * self.width * self.thickness

    @property
    def beam_EI(self) -> float:
        return self.youngs_modulus * self.width * self.thickness**3 / 12.0


def _pzt(face: str, start: float = 0.0, permittivity: float = 1.5e-8) -> Patch:
    return Patch(
        start=start, length=0.2, width=0.05, thickness=0.75e-3, youngs_modulus=63e9,
        density=7600.0, d31=-110e-12, permittivity=permittivity, face=face, polarity=1,
    )


#: Table 1 of the paper (hub inertia 0.1 kg m^2, no tip mass), written out independently.
PAPER = ArmSpec(
    length=1.0, width=0.05, thickness=0.004, youngs_modulus=76e9, density=2840.0,
    hub_inertia=0.1, tip_mass=0.0, actuator=_pzt("top"), sensor=_pzt("bottom"),
)


def spec_from_parameters(p) -> ArmSpec:
    """Build an :class:`ArmSpec` from any object with the attributes of ``ArmParameters``.

    Duck-typed so that this module never imports the library.
    """

    def patch(q):
        if q is None:
            return None
        return Patch(
            start=float(q.start), length=float(q.length), width=float(q.width),
            thickness=float(q.thickness), youngs_modulus=float(q.youngs_modulus),
            density=float(q.density), d31=float(q.d31), permittivity=float(q.permittivity),
            face=str(q.face), polarity=int(q.polarity),
        )

    b = p.beam
    return ArmSpec(
        length=float(b.length), width=float(b.width), thickness=float(b.thickness),
        youngs_modulus=float(b.youngs_modulus), density=float(b.density),
        hub_inertia=float(p.hub_inertia), tip_mass=float(p.tip_mass),
        actuator=patch(p.actuator), sensor=patch(p.sensor),
    )


# --------------------------------------------------------------------------------------------
# Section properties from the layer stack
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Section:
    a: float
    b: float
    rhoA: float
    EI: float
    y_n: float  # composite neutral axis height
    patches: tuple  # patches covering this segment


def _section_properties(spec: ArmSpec, patches) -> tuple[float, float, float]:
    # layers: (E, rho, width, thickness, centroid)
    layers = [(spec.youngs_modulus, spec.density, spec.width, spec.thickness, 0.0)]
    for q in patches:
        layers.append(
            (q.youngs_modulus, q.density, q.width, q.thickness, q.centroid(spec.thickness))
        )
    rhoA = sum(rho * w * t for _, rho, w, t, _ in layers)
    EA = sum(E * w * t for E, _, w, t, _ in layers)
    y_n = sum(E * w * t * yc for E, _, w, t, yc in layers) / EA
    EI = sum(E * (w * t**3 / 12.0 + w * t * (yc - y_n) ** 2) for E, _, w, t, yc in layers)
    return rhoA, EI, y_n


def sections(spec: ArmSpec) -> list[Section]:
    """Piecewise-uniform segments of the arm, split at every patch edge."""
    L = spec.length
    pts = {0.0, L}
    for q in spec.patches:
        for x in (q.start, q.end):
            if 0.0 < x < L:
                pts.add(float(x))
    xs = sorted(pts)
    out = []
    for a, b in itertools.pairwise(xs):
        if b - a <= 1e-14 * L:
            continue
        mid = 0.5 * (a + b)
        cover = tuple(q for q in spec.patches if q.start < mid < q.end)
        rhoA, EI, y_n = _section_properties(spec, cover)
        out.append(Section(a, b, rhoA, EI, y_n, cover))
    return out


# --------------------------------------------------------------------------------------------
# Hermite-cubic finite elements, absolute coordinates
# --------------------------------------------------------------------------------------------
def _element(h: float, EI: float, rhoA: float) -> tuple[np.ndarray, np.ndarray]:
    k = EI / h**3 * np.array(
        [
            [12.0, 6 * h, -12.0, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12.0, -6 * h, 12.0, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h],
        ]
    )
    m = rhoA * h / 420.0 * np.array(
        [
            [156.0, 22 * h, 54.0, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54.0, 13 * h, 156.0, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
        ]
    )
    return k, m


def _mesh(spec: ArmSpec, n_elem: int) -> tuple[np.ndarray, list[Section]]:
    """Element end points and per-element section; about ``n_elem`` elements in total."""
    secs = sections(spec)
    xs = [0.0]
    elem_sec = []
    for s in secs:
        m = max(1, round(n_elem * (s.b - s.a) / spec.length))
        xs.extend(np.linspace(s.a, s.b, m + 1)[1:].tolist())
        elem_sec.extend([s] * m)
    return np.asarray(xs), elem_sec


def fe_matrices(spec: ArmSpec, n_elem: int, hub: str = "free"):
    """Assemble sparse ``K, M`` of the FE arm model.

    DOFs (``hub='free'``): ``[theta, y_1, y'_1, ..., y_N, y'_N]`` where ``theta = y'(0)``;
    with ``hub='clamped'`` the ``theta`` DOF is removed. Returns ``(K, M, tip_dof, x_nodes)``.
    """
    xs, esec = _mesh(spec, n_elem)
    ne = len(esec)
    ndof_full = 2 * (ne + 1)
    rows, cols, kv, mv = [], [], [], []
    for e in range(ne):
        h = xs[e + 1] - xs[e]
        k, m = _element(h, esec[e].EI, esec[e].rhoA)
        idx = np.arange(2 * e, 2 * e + 4)
        rr, cc = np.meshgrid(idx, idx, indexing="ij")
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        kv.append(k.ravel())
        mv.append(m.ravel())
    rows = np.concatenate(rows)
    cols = np.concatenate(cols)
    K = scipy.sparse.coo_matrix((np.concatenate(kv), (rows, cols)), (ndof_full,) * 2).tocsr()
    M = scipy.sparse.coo_matrix((np.concatenate(mv), (rows, cols)), (ndof_full,) * 2).tolil()
    M[1, 1] += spec.hub_inertia
    tip = 2 * ne
    M[tip, tip] += spec.tip_mass
    M = M.tocsr()
    keep = np.arange(1, ndof_full) if hub == "free" else np.arange(2, ndof_full)
    if hub not in ("free", "clamped"):
        raise ValueError(hub)
    K = K[keep][:, keep]
    M = M[keep][:, keep]
    return K, M, tip - keep[0], xs


def _flexibility(xs: np.ndarray, esec: list[Section]) -> np.ndarray:
    """Exact flexibility matrix of the clamped beam for the DOFs ``[w_1, w'_1, ..., w_N, w'_N]``.

    Hermite cubics reproduce the exact static solution under nodal loads when ``EI`` is constant
    per element, so this is exactly ``K_c^{-1}`` of the FE model, but obtained without factorising
    the ``cond ~ N^4`` stiffness matrix. With ``m = min(x, xi)`` and
    ``I_k(m) = int_0^m s^k / EI ds``:
    deflection/force ``x xi I0 - (x + xi) I1 + I2``, slope/force ``xi I0 - I1``,
    deflection/moment ``x I0 - I1``, slope/moment ``I0``.
    """
    inv_ei = np.array([1.0 / s.EI for s in esec])
    a, b = xs[:-1], xs[1:]
    I0 = np.concatenate([[0.0], np.cumsum(inv_ei * (b - a))])
    I1 = np.concatenate([[0.0], np.cumsum(inv_ei * (b**2 - a**2) / 2.0)])
    I2 = np.concatenate([[0.0], np.cumsum(inv_ei * (b**3 - a**3) / 3.0)])
    x = xs[1:]
    n = len(x)
    idx = np.minimum.outer(np.arange(1, n + 1), np.arange(1, n + 1))  # node index of min(x, xi)
    X, XI = x[:, None], x[None, :]
    i0, i1, i2 = I0[idx], I1[idx], I2[idx]
    F = np.empty((2 * n, 2 * n))
    F[0::2, 0::2] = X * XI * i0 - (X + XI) * i1 + i2
    F[1::2, 0::2] = XI * i0 - i1
    F[0::2, 1::2] = X * i0 - i1
    F[1::2, 1::2] = i0
    return F


def fe_frequencies(spec: ArmSpec, n: int, hub: str = "free", n_elem: int = 200) -> np.ndarray:
    """First ``n`` flexible frequencies [Hz] of the FE model.

    The absolute-coordinate model ``(K, M)`` of :func:`fe_matrices` is solved in the exactly
    equivalent hub frame ``y = x theta + w``: with ``T`` the map ``[theta, w] -> absolute DOFs``,
    ``T^T K T = diag(0, K_c)`` (the rigid mode has no strain energy) and ``T^T M T`` is
    partitioned as ``[[m_tt, m_tw], [m_wt, M_ww]]``. Eliminating the hub equation gives
    ``K_c w = omega^2 (M_ww - m_wt m_tw / m_tt) w`` (free hub; ``M_ww`` alone when locked),
    solved as the symmetric eigenproblem of ``R F R^T`` with ``F = K_c^{-1}`` the exact
    flexibility and ``R R^T`` the Cholesky factorisation of the mass matrix. The largest
    eigenvalues ``1/omega^2`` are then accurate to round-off relative to ``1/omega_1^2``.
    """
    if hub not in ("free", "clamped"):
        raise ValueError(hub)
    _, M, _, xs = fe_matrices(spec, n_elem, "free")
    M = M.toarray()  # DOFs [theta, y_1, y'_1, ..., y_N, y'_N]
    _, esec = _mesh(spec, n_elem)
    nw = M.shape[0] - 1
    if hub == "free":
        T = np.zeros((nw + 1, nw + 1))
        T[0, 0] = 1.0
        T[1::2, 0] = xs[1:]  # y_i = x_i theta + w_i
        T[2::2, 0] = 1.0  # y'_i = theta + w'_i
        T[1:, 1:] = np.eye(nw)
        Mh = T.T @ M @ T
        Ms = Mh[1:, 1:] - np.outer(Mh[1:, 0], Mh[0, 1:]) / Mh[0, 0]
    else:
        Ms = M[1:, 1:]
    F = _flexibility(xs, esec)
    Lc = np.linalg.cholesky(0.5 * (Ms + Ms.T))
    A = Lc.T @ F @ Lc
    mu = scipy.linalg.eigh(0.5 * (A + A.T), eigvals_only=True,
                           subset_by_index=[nw - n, nw - 1])
    w2 = np.sort(1.0 / mu)
    return np.sqrt(w2) / (2 * math.pi)


def converged_frequencies(
    spec: ArmSpec, n: int, hub: str = "free", n_elem: int = 400
) -> tuple[np.ndarray, np.ndarray]:
    """Richardson-extrapolated FE frequencies and a bound on their error.

    ``f_h`` from ``n_elem`` and ``f_h2`` from ``2 n_elem`` elements; the Hermite-cubic error is
    ``~ h^4`` and positive (FE frequencies are upper bounds), so
    ``f = f_h2 - (f_h - f_h2) / 15``. The returned ``err`` is ``(f_h - f_h2) / 15``, the size of
    the correction, which bounds the error of ``f`` in the asymptotic range with a wide margin
    (the remaining error is ``O(h^6)``). ``f - err`` is therefore a safe *lower* reference.
    """
    f1 = fe_frequencies(spec, n, hub, n_elem)
    f2 = fe_frequencies(spec, n, hub, 2 * n_elem)
    corr = (f1 - f2) / 15.0
    return f2 - corr, np.abs(corr)


# --------------------------------------------------------------------------------------------
# Static actuator response, hub locked (analytic)
# --------------------------------------------------------------------------------------------
def _actuator_curvature_per_volt(spec: ArmSpec, s: Section) -> float:
    """Static curvature per volt in a segment: ``w'' = -k_a / EI`` inside the actuator."""
    q = spec.actuator
    if q is None or q not in s.patches:
        return 0.0
    h = q.centroid(spec.thickness) - s.y_n
    k_a = q.polarity * q.e31 * q.width * h
    return -k_a / s.EI


def static_tip_per_volt(spec: ArmSpec) -> float:
    """Tip deflection per actuator volt, hub locked: ``int_0^L w''(x) (L - x) dx``."""
    L = spec.length
    tip = 0.0
    for s in sections(spec):
        c = _actuator_curvature_per_volt(spec, s)
        tip += c * 0.5 * ((L - s.a) ** 2 - (L - s.b) ** 2)
    return tip


def static_sensor_per_volt(spec: ArmSpec) -> float:
    """Open-circuit sensor voltage per actuator volt, hub locked.

    ``v_ps = pol e31 w_p h_s / C_p (w'(x2) - w'(x1))`` with ``h_s`` the sensor mid-plane height
    above the neutral axis (evaluated per segment if the neutral axis varies over the sensor).
    """
    q = spec.sensor
    if q is None:
        return 0.0
    v = 0.0
    for s in sections(spec):
        if q not in s.patches:
            continue
        h_s = q.centroid(spec.thickness) - s.y_n
        v += h_s * _actuator_curvature_per_volt(spec, s) * (s.b - s.a)
    return q.polarity * q.e31 * q.width * v / q.capacitance


def fe_static_tip_per_volt(spec: ArmSpec, n_elem: int = 50) -> float:
    """Same as :func:`static_tip_per_volt` with the FE model (patch = end moments).

    Used only to cross-check the analytic formula: Hermite cubics are exact at the nodes for
    piecewise-constant moment loads.
    """
    K, _, tip, xs = fe_matrices(spec, n_elem, "clamped")
    f = np.zeros(K.shape[0])
    secs = {(s.a, s.b): s for s in sections(spec)}
    for s in secs.values():
        c = _actuator_curvature_per_volt(spec, s)
        if c == 0.0:
            continue
        k_a = -c * s.EI  # bending moment per volt of the actuator in this segment
        # generalised force  -k_a [N'(b) - N'(a)]  on the slope DOFs at the segment ends
        for x, load in ((s.a, k_a), (s.b, -k_a)):
            node = int(np.argmin(np.abs(xs - x)))
            if node > 0:  # node 0 is clamped
                f[2 * node - 1] += load  # clamped DOFs: [y_1, y'_1, ...]
    u = scipy.sparse.linalg.spsolve(K.tocsc(), f)
    return float(u[tip])
