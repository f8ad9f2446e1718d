"""Section properties of the patch-covered beam and its clamped-free shape functions.

The assumed modes of :class:`smartbeam.FlexibleArm` are the clamped-free modes
of the *stepped* beam (patches and tip mass included), so they already carry
the stiffness and mass steps that the patches make at the root. They come from
a Hermite-cubic finite-element solve on a fixed fine mesh with a node at every
patch edge; between nodes they are the cubic Hermite interpolants, so every
Ritz integral (mass, stiffness, actuator, sensor) is exact for them.

The lowest clamped modes of the mesh are found by a shift-invert Lanczos
iteration whose operator ``K^-1 M`` applies the exact static flexibility of the
clamped beam (:meth:`ClampedShapes.static_deflection`, a moment integration,
not a factorisation of the ill-conditioned mesh stiffness), converged to a
residual of a few round-offs (see :func:`clamped_shapes`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ..exceptions import ParameterWarning
from .parameters import ArmParameters

__all__ = ["ClampedShapes", "Section", "clamped_shapes", "clamped_shapes_batch", "loop_couplings",
           "patch_couplings", "sections"]

#: Elements of the fixed mesh the shape functions live on. Fixed (not chosen per
#: n_modes) so that the Ritz subspaces are nested and frequencies fall
#: monotonically as modes are added.
MESH_ELEMENTS = 240

#: Largest number of assumed modes supported: mode 40 still has more than eight
#: elements per half wavelength on the fixed mesh (frequency error < 1e-4).
MAX_MODES = 40

#: Convergence of the clamped eigen-solve: every returned mode has a residual
#: ``||K^-1 M x - mu x||_M <= _EIG_TOL * mu_1`` (mu = 1 / omega^2, x M-normalised),
#: a few units of round-off of the operator's largest eigenvalue.
_EIG_TOL = 4e-15


@dataclass(frozen=True)
class Section:
    """Uniform segment of the beam between two patch edges.

    Attributes
    ----------
    start, end : float
        Segment ends [m].
    mass_per_length : float
        rho*A of the layer stack [kg/m].
    bending_stiffness : float
        E*I about the segment's own neutral axis [N m^2].
    neutral_axis : float
        Height y_n of the neutral axis above the beam mid-plane [m].
    moment_arms : dict
        For each patch covering the segment, patch mid-plane height minus
        ``neutral_axis`` [m].
    """

    start: float
    end: float
    mass_per_length: float
    bending_stiffness: float
    neutral_axis: float
    moment_arms: dict


def _patch_layer(patch, beam_thickness):
    """(E*A, rho*A, centroid height, own second moment) of one patch layer."""
    area = patch.width * patch.thickness
    offset = (beam_thickness + patch.thickness) / 2.0
    centroid = offset if patch.face == "top" else -offset
    return (patch.youngs_modulus * area, patch.density * area, centroid,
            patch.youngs_modulus * patch.width * patch.thickness**3 / 12.0)


def sections(params: ArmParameters) -> list[Section]:
    """Split the beam into uniform segments at every patch edge.

    Each segment is a layer stack (beam centred on y = 0, patches on its faces);
    the neutral axis is the modulus-weighted centroid of the stack and E*I is
    taken about it (Euler-Bernoulli bending, no axial deformation).

    Parameters
    ----------
    params : ArmParameters

    Returns
    -------
    list of Section
        Ordered from hub to tip, covering [0, L].

    Examples
    --------
    >>> segs = sections(ArmParameters.paper())
    >>> [(s.start, s.end) for s in segs]
    [(0.0, 0.2), (0.2, 1.0)]
    >>> round(segs[0].bending_stiffness / segs[1].bending_stiffness, 2)
    2.33
    """
    beam = params.beam
    edges = {0.0, beam.length}
    for patch in params.patches.values():
        edges.update((patch.start, min(patch.end, beam.length)))
    edges = sorted(edges)
    # merge edges closer than round-off (a patch that ends where another starts)
    merged = [edges[0]]
    for x in edges[1:]:
        if x - merged[-1] > 1e-12 * beam.length:
            merged.append(x)
    merged[-1] = beam.length

    beam_ea = beam.youngs_modulus * beam.width * beam.thickness
    beam_ei_own = beam.bending_stiffness
    result = []
    for a, b in itertools.pairwise(merged):
        middle = 0.5 * (a + b)
        layers = [(beam_ea, beam.mass_per_length, 0.0, beam_ei_own)]
        covering = {}
        for name, patch in params.patches.items():
            if patch.start <= middle <= patch.end:
                layer = _patch_layer(patch, beam.thickness)
                layers.append(layer)
                covering[name] = layer[2]
        ea = sum(layer[0] for layer in layers)
        neutral = sum(layer[0] * layer[2] for layer in layers) / ea
        ei = sum(own + eak * (yc - neutral) ** 2 for eak, _, yc, own in layers)
        rho_a = sum(layer[1] for layer in layers)
        arms = {name: yc - neutral for name, yc in covering.items()}
        result.append(Section(a, b, rho_a, ei, neutral, arms))
    return result


def _element_matrices(h, ei, rho_a):
    """Hermite-cubic element stiffness and consistent mass for arrays of elements.

    DOFs per element (w1, w1', w2, w2'); returns arrays of shape (n_el, 4, 4).
    """
    h = np.asarray(h, dtype=float)
    h6, h4, h2 = 6 * h, 4 * h * h, 2 * h * h
    k = np.empty((h.size, 4, 4))
    for (i, j), value in {(0, 0): 12.0, (0, 1): h6, (0, 2): -12.0, (0, 3): h6,
                          (1, 1): h4, (1, 2): -h6, (1, 3): h2,
                          (2, 2): 12.0, (2, 3): -h6, (3, 3): h4}.items():
        k[:, i, j] = k[:, j, i] = value
    k *= (np.asarray(ei, dtype=float) / h**3)[:, None, None]
    h22, h13, h3 = 22 * h, 13 * h, 3 * h * h
    m = np.empty((h.size, 4, 4))
    for (i, j), value in {(0, 0): 156.0, (0, 1): h22, (0, 2): 54.0, (0, 3): -h13,
                          (1, 1): h4, (1, 2): h13, (1, 3): -h3,
                          (2, 2): 156.0, (2, 3): -h22, (3, 3): h4}.items():
        m[:, i, j] = m[:, j, i] = value
    m *= (np.asarray(rho_a, dtype=float) * h / 420.0)[:, None, None]
    return k, m


@functools.lru_cache(maxsize=16)
def _pattern(n_el, n_dof, extra):
    """The CSC structure of an assembled mesh matrix and where each element-block entry
    (and each ``extra`` diagonal index) lands in its data: the same for every arm on a
    mesh of ``n_el`` elements."""
    dofs = 2 * np.arange(n_el)[:, None] + np.arange(4)[None, :]
    rows = np.concatenate([np.repeat(dofs, 4, axis=1).ravel(), np.asarray(extra, dtype=int)])
    cols = np.concatenate([np.tile(dofs, (1, 4)).ravel(), np.asarray(extra, dtype=int)])
    entries, slot = np.unique(cols * n_dof + rows, return_inverse=True)  # column-major
    indices = (entries % n_dof).astype(np.int32)
    indptr = np.searchsorted(entries // n_dof, np.arange(n_dof + 1)).astype(np.int32)
    for array in (indices, indptr, slot):
        array.setflags(write=False)
    return indices, indptr, slot


def _assemble(blocks, n_dof, extra_diagonal=None):
    """Sum element blocks (n_el, 4, 4) into a CSC matrix; ``extra_diagonal = (indices,
    values)`` adds point terms on the diagonal."""
    index, values = extra_diagonal if extra_diagonal is not None else ((), ())
    indices, indptr, slot = _pattern(blocks.shape[0], n_dof, tuple(int(i) for i in index))
    # at most two terms meet in an entry (two elements at a node, or one and a point
    # term): their sum does not depend on the order, so this is scipy's COO sum exactly
    data = np.bincount(slot, weights=np.concatenate([blocks.ravel(), np.asarray(values,
                                                                                 dtype=float)]),
                       minlength=indices.size)
    return scipy.sparse.csc_matrix((data, indices.copy(), indptr.copy()), shape=(n_dof, n_dof))


class _FlexibilityOperator:
    """``K^-1`` of the clamped mesh (node 0 fixed) by integrating the bending moment.

    With point forces F_i and couples C_i at nodes 1..N the moment
    ``M(x) = sum_{x_i > x} F_i (x_i - x) + C_i`` is linear on each element and
    ``EI w'' = M`` integrates in closed form; Hermite cubics are nodally exact for a
    piecewise-constant EI, so this is the mesh's ``K^-1`` to round-off, without
    factorising K (condition number ~ N^4). See :meth:`ClampedShapes.static_deflection`.
    """

    def __init__(self, nodes, element_stiffness):
        h = np.diff(nodes)
        inv_ei = 1.0 / np.asarray(element_stiffness, dtype=float)
        # the element terms as vectors (for one load vector, the Lanczos iteration's) and
        # as columns (for several): the same numbers
        self.vectors = (h, h[1:], 0.5 * h * inv_ei, h * h * inv_ei / 6.0)
        self.columns = tuple(x[:, None] for x in self.vectors)

    def solve(self, free_loads):
        """Deflections and slopes of nodes 1..N (interleaved, shape of ``free_loads``: a
        vector or columns) under the generalised forces ``free_loads`` on the same DOFs."""
        h, h_next, slope_gain, defl_gain = \
            self.vectors if free_loads.ndim == 1 else self.columns
        force, couple = free_loads[0::2], free_loads[1::2]
        # shear carried by element e: sum of the forces on nodes e+1..N
        shear = force[::-1].cumsum(axis=0)[::-1]
        # moment just left of node e+1 (right end of element e), accumulated from the tip
        step = couple.copy()
        step[:-1] += shear[1:] * h_next
        m_right = step[::-1].cumsum(axis=0)[::-1]
        m_left = m_right + shear * h
        slope = ((m_left + m_right) * slope_gain).cumsum(axis=0)
        m_left *= 2.0
        m_left += m_right
        m_left *= defl_gain  # now the deflection increment of each element
        m_left[1:] += slope[:-1] * h_next
        out = np.empty_like(free_loads)
        out[0::2] = m_left.cumsum(axis=0)
        out[1::2] = slope
        return out


class _SpringRootFlexibility:
    """``K^-1`` of the mesh whose root slope (DOF 1) is held by a rotational spring
    ``k`` (node 0's deflection fixed): the clamped solution plus the rigid rotation
    ``psi x`` with ``k psi`` = the loads' moment about the root (the two parts are
    decoupled: a rigid rotation has no curvature). DOFs ``[w'(0), w_1, w'_1, ...]``."""

    def __init__(self, nodes, element_stiffness, root_stiffness):
        self.clamped = _FlexibilityOperator(nodes, element_stiffness)
        self.x_vector = np.asarray(nodes[1:], dtype=float)
        self.x = self.x_vector[:, None]
        self.compliance = 1.0 / float(root_stiffness)

    def solve(self, free_loads):
        """As :meth:`_FlexibilityOperator.solve` (a vector or columns)."""
        x = self.x_vector if free_loads.ndim == 1 else self.x
        rest = free_loads[1:]
        out = np.empty_like(free_loads)
        out[1:] = self.clamped.solve(rest)
        psi = (free_loads[0] + (x * rest[0::2]).sum(axis=0)
               + rest[1::2].sum(axis=0)) * self.compliance
        out[0] = psi
        out[1::2] += x * psi
        out[2::2] += psi
        return out


def _lowest_modes(mass, flexibility, n_modes):
    """Lowest ``n_modes`` eigenpairs of ``K u = lam M u`` by shift-invert Lanczos.

    Lanczos on ``OP = K^-1 M`` (self-adjoint in the M inner product) with full
    re-orthogonalisation, from the fixed start vector ``OP 1``; the tridiagonal
    projection gives the Ritz pairs and their residuals ``beta_m |s_mj|``. Steps are
    added until every wanted pair has ``||OP x - mu x||_M <= _EIG_TOL mu_1``.

    Returns
    -------
    (lam, vectors) ascending, or None if that is not reached in ``4 n + 40`` steps.
    """
    n_free = mass.shape[0]
    max_steps = min(n_free - 1, 4 * n_modes + 40)
    basis = np.empty((max_steps + 1, n_free))
    m_basis = np.empty_like(basis)
    alpha, beta = np.empty(max_steps), np.empty(max_steps)
    v = flexibility.solve(mass @ np.ones(n_free))
    mv = mass @ v
    norm = math.sqrt(v @ mv)
    basis[0], m_basis[0] = v / norm, mv / norm
    check = max(n_modes + 8, 2 * n_modes)  # first step count worth a convergence test
    for k in range(max_steps):
        w = flexibility.solve(m_basis[k])
        alpha[k] = m_basis[k] @ w
        for _ in range(2):  # full re-orthogonalisation, twice (the three-term part included)
            w -= basis[:k + 1].T @ (m_basis[:k + 1] @ w)
        mw = mass @ w
        norm = math.sqrt(max(w @ mw, 0.0))
        beta[k] = norm
        m = k + 1
        if not norm > 0.0:  # pragma: no cover - an invariant subspace: not met here
            return None
        basis[m], m_basis[m] = w / norm, mw / norm
        if m < check:
            continue
        mu, s = scipy.linalg.eigh_tridiagonal(alpha[:m], beta[:m - 1], select="i",
                                              select_range=(m - n_modes, m - 1))
        mu, s = mu[::-1], s[:, ::-1]
        if mu[-1] > 0 and np.all(norm * np.abs(s[-1]) <= _EIG_TOL * mu[0]):
            return 1.0 / mu, basis[:m].T @ s
        check = m + max(2, n_modes // 4)
    return None  # pragma: no cover - not met on the supported meshes and modes


def _lowest_modes_arpack(stiffness, mass, flexibility, n_modes):
    """The same eigenpairs by ARPACK (shift-invert Lanczos about 0, the exact flexibility as
    the inverse): the fallback of :func:`_lowest_modes`."""
    n_free = mass.shape[0]
    op_inv = scipy.sparse.linalg.LinearOperator(
        (n_free, n_free), matvec=lambda x: flexibility.solve(x.reshape(n_free, -1)).ravel(),
        dtype=float)
    eigenvalues, vectors = scipy.sparse.linalg.eigsh(
        stiffness, k=n_modes, M=mass, sigma=0.0, which="LM", OPinv=op_inv,
        ncv=min(n_free, max(2 * n_modes + 1, 20)), v0=np.ones(n_free), tol=0.0)
    order = np.argsort(eigenvalues)
    return eigenvalues[order], vectors[:, order]


@dataclass(frozen=True)
class ClampedShapes:
    """Clamped-free modes of the stepped beam on a Hermite mesh.

    Attributes
    ----------
    nodes : ndarray, shape (N+1,)
        Mesh node positions [m] (node 0 at the hub).
    nodal : ndarray, shape (2(N+1), n)
        Nodal values and slopes of each shape (node 0 clamped: zeros).
    omega : ndarray, shape (n,)
        Clamped-free circular frequencies [rad/s].
    mass, stiffness : scipy.sparse matrix, shape (2(N+1), 2(N+1))
        Assembled FE matrices (unconstrained), used for the exact Ritz integrals.
    element_stiffness : ndarray, shape (N,)
        E*I of each element [N m^2].
    root_stiffness : float
        Rotational spring k_r [N m/rad] holding the root slope (DOF 1); ``inf``: the
        root is clamped (``w'(0) = 0``). A finite spring's energy ``1/2 k_r w'(0)^2``
        is part of :meth:`stiffness_gram` and :meth:`static_deflection` (not of
        ``stiffness``, the beam's elements alone).
    """

    nodes: np.ndarray
    nodal: np.ndarray
    omega: np.ndarray
    mass: np.ndarray
    stiffness: np.ndarray
    element_stiffness: np.ndarray
    root_stiffness: float = math.inf

    def stiffness_gram(self, nodal=None):
        """Exact Ritz stiffness ``int EI phi_i'' phi_j'' dx`` of the shapes.

        The curvature of a Hermite cubic is linear on each element, so two
        Gauss points per element integrate the product exactly. Summing
        curvatures avoids the quadratic form ``nodal' K nodal``, whose entries
        of order EI/h^3 cancel down to the result and lose about seven digits.
        """
        nodal = self.nodal if nodal is None else nodal
        h = np.diff(self.nodes)
        weights = np.tile(0.5 * h * self.element_stiffness, 2)
        curvature = _combine(_gauss_curvature(self.nodes.tobytes()), nodal)
        gram = curvature.T @ (weights[:, None] * curvature)
        if not math.isinf(self.root_stiffness):  # the root spring, on the root slope
            gram = gram + self.root_stiffness * np.outer(nodal[1], nodal[1])
        return 0.5 * (gram + gram.T)

    def evaluate(self, x, derivative=0):
        """Shape functions (or their derivatives) at positions x.

        Parameters
        ----------
        x : array_like
            Positions in [0, L] [m].
        derivative : {0, 1, 2}
            0: deflection, 1: slope, 2: curvature.

        Returns
        -------
        ndarray, shape (len(x), n)
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        length = self.nodes[-1]
        if np.any(~np.isfinite(x)) or np.any(x < -1e-12 * length) or \
                np.any(x > length * (1 + 1e-12)):
            raise ValueError(f"x must lie in [0, L = {length:g} m]")
        if derivative not in (0, 1, 2):
            raise ValueError(f"derivative must be 0, 1 or 2, got {derivative!r}")
        return _combine(_interpolation(self.nodes, np.clip(x, 0.0, length), derivative),
                        self.nodal)

    def node_index(self, x):
        """Index of the mesh node at position x [m] (every section edge is a node).

        Raises
        ------
        ValueError
            If no node lies within 1e-9 L of x.
        """
        k = int(np.argmin(np.abs(self.nodes - x)))
        if abs(self.nodes[k] - x) > 1e-9 * self.nodes[-1]:
            raise ValueError(f"no mesh node at x = {x!r} m")
        return k

    def static_deflection(self, loads):
        """Exact static deflection of the clamped beam under nodal loads.

        Solves ``K u = loads`` with node 0 clamped (``u = 0`` there; loads on
        node 0 are taken by the clamp; with a finite :attr:`root_stiffness` the root
        slope is free, the spring taking the loads' moment about the root, and only the
        deflection of node 0 is held), not by factorising the mesh stiffness
        (condition number ~ N^4) but by integrating the bending moment: with
        point forces F_i and moments C_i at the nodes the moment
        ``M(x) = sum_{x_i > x} F_i (x_i - x) + C_i`` is linear on each element,
        and ``EI w'' = M`` integrates in closed form. Hermite cubics are
        nodally exact for a piecewise-constant EI, so this is the exact beam
        solution at the nodes (and ``K^-1 loads`` of the mesh) to round-off,
        whatever the mesh size. Consistent load vectors of distributed loads
        (``mass @ u_rigid`` for an inertial load) are exact in the same sense.

        Parameters
        ----------
        loads : array_like, shape (2(N+1),) or (2(N+1), k)
            Generalised nodal forces: [N] on the deflection DOFs (even
            indices), [N m] on the slope DOFs (odd indices).

        Returns
        -------
        ndarray, same shape as ``loads``
            Nodal deflections and slopes (zero at node 0).
        """
        loads = np.asarray(loads, dtype=float)
        flat = loads.ndim == 1
        f = loads.reshape(loads.shape[0], -1)
        out = np.zeros_like(f)
        if math.isinf(self.root_stiffness):
            out[2:] = _FlexibilityOperator(self.nodes, self.element_stiffness).solve(f[2:])
        else:
            out[1:] = _SpringRootFlexibility(self.nodes, self.element_stiffness,
                                             self.root_stiffness).solve(f[1:])
        return out[:, 0] if flat else out.reshape(loads.shape)

    def nodal_vector(self, values, slopes):
        """Nodal vector of the mesh interpolant with given node values and slopes."""
        vec = np.empty(2 * len(self.nodes))
        vec[0::2] = values
        vec[1::2] = slopes
        return vec


def _interpolation(nodes, x, derivative):
    """(DOF index of each point's element, the four Hermite basis functions' values or
    derivatives at the points): the mesh interpolant at ``x`` (in ``[0, L]``) is
    ``sum_k basis[k] * nodal[dofs + k]`` (:func:`_combine`)."""
    element = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
    x0 = nodes[element]
    h = nodes[element + 1] - x0
    s = (x - x0) / h
    if derivative == 0:
        basis = [1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3),
                 3 * s**2 - 2 * s**3, h * (-s**2 + s**3)]
    elif derivative == 1:
        basis = [(-6 * s + 6 * s**2) / h, 1 - 4 * s + 3 * s**2,
                 (6 * s - 6 * s**2) / h, -2 * s + 3 * s**2]
    else:
        basis = [(-6 + 12 * s) / h**2, (-4 + 6 * s) / h,
                 (6 - 12 * s) / h**2, (-2 + 6 * s) / h]
    return 2 * element, [n_k[:, None] for n_k in basis]


def _combine(interpolation, nodal):
    """The interpolant of the columns of ``nodal`` from :func:`_interpolation`."""
    dofs, basis = interpolation
    result = np.zeros((dofs.size, nodal.shape[1]))
    for k, n_k in enumerate(basis):
        result += n_k * nodal[dofs + k]
    return result


@functools.lru_cache(maxsize=16)
def _gauss_curvature(nodes_bytes):
    """:func:`_interpolation` of the curvature at the two Gauss points of every element
    (:meth:`ClampedShapes.stiffness_gram`): the same for every arm on a mesh."""
    nodes = np.frombuffer(nodes_bytes)
    h = np.diff(nodes)
    offset = 0.5 / math.sqrt(3.0)
    x = np.concatenate([nodes[:-1] + (0.5 - offset) * h, nodes[:-1] + (0.5 + offset) * h])
    dofs, basis = _interpolation(nodes, x, 2)
    for array in (dofs, *basis):
        array.setflags(write=False)
    return dofs, basis


def _mesh(params, n_elements):
    """Nodes with an element boundary at every section edge, sizes nearly uniform."""
    segs = sections(params)
    length = params.beam.length
    nodes = [0.0]
    for seg in segs:
        count = max(2, round(n_elements * (seg.end - seg.start) / length))
        nodes.extend(np.linspace(seg.start, seg.end, count + 1)[1:])
    return segs, np.asarray(nodes)


def clamped_shapes(params: ArmParameters, n_modes: int,
                   n_elements: int = MESH_ELEMENTS) -> ClampedShapes:
    """Mass-normalised clamped-free modes of the patch-covered beam with its tip mass.

    Parameters
    ----------
    params : ArmParameters
    n_modes : int
        Number of modes, 1 to :data:`MAX_MODES`.
    n_elements : int, optional
        Approximate number of Hermite elements of the mesh.

    Returns
    -------
    ClampedShapes
        Shapes with ``int rhoA phi_i phi_j dx + m_tip phi_i(L) phi_j(L) = delta_ij``
        and positive tip deflection.

    Notes
    -----
    The clamped eigenproblem ``K u = omega^2 M u`` of the mesh is solved by
    shift-invert Lanczos on ``K^-1 M`` with the exact static flexibility as ``K^-1``
    (:meth:`ClampedShapes.static_deflection`), from a fixed start vector, until every
    mode's residual ``||K^-1 M u - u / omega^2||_M`` is below ``4e-15 / omega_1^2``:
    the eigenvectors are then exact for the mesh to a few round-offs of the operator.
    (A factorisation of K, as a sparse shift-invert solver uses, loses about eight
    digits to its N^4 conditioning; the shapes then carry residuals near 1e-10.)

    Examples
    --------
    >>> shapes = clamped_shapes(ArmParameters.paper(), 3)
    >>> (shapes.omega / (2 * np.pi)).round(3)
    array([ 4.115, 23.74 , 61.976])
    >>> bool(np.allclose(shapes.nodal.T @ shapes.mass @ shapes.nodal, np.eye(3)))
    True
    """
    # the shapes do not depend on the hub inertia: arms that differ only there (a robust
    # analysis steps it) share one computation
    try:
        with warnings.catch_warnings():  # the arm warned when it was made: not again
            warnings.simplefilter("ignore", ParameterWarning)
            key = (dataclasses.replace(params, hub_inertia=1.0), int(n_modes),
                   int(n_elements))
        hash(key)
    except (TypeError, ValueError):  # an unhashable field: no cache
        return _compute_clamped_shapes(params, n_modes, n_elements)
    return _clamped_shapes_cached(key)


@functools.lru_cache(maxsize=32)
def _clamped_shapes_cached(key):
    params, n_modes, n_elements = key
    shapes = _compute_clamped_shapes(params, n_modes, n_elements)
    for array in (shapes.nodes, shapes.nodal, shapes.omega, shapes.element_stiffness):
        array.setflags(write=False)
    return shapes


def _mesh_problem(params, n_elements):
    """The clamped eigenproblem of an arm's mesh: (nodes, ei, mass, stiffness, first free
    DOF, its flexibility operator, the free block of the mass matrix, the free stiffness)."""
    segs, nodes = _mesh(params, n_elements)
    n_dof = 2 * len(nodes)
    lengths = np.diff(nodes)
    owner = np.searchsorted([s.end for s in segs], 0.5 * (nodes[:-1] + nodes[1:]))
    ei = np.array([s.bending_stiffness for s in segs])[owner]
    rho_a = np.array([s.mass_per_length for s in segs])[owner]
    k_el, m_el = _element_matrices(lengths, ei, rho_a)
    # payload mass on the tip deflection, its rotary inertia on the tip slope
    tip = (np.array([n_dof - 2, n_dof - 1]), np.array([params.tip_mass, params.tip_inertia]))
    if params.root_inertia > 0:  # a clamp block on the beam side of the root joint
        tip = (np.r_[1, tip[0]], np.r_[params.root_inertia, tip[1]])
    stiffness = _assemble(k_el, n_dof)
    mass = _assemble(m_el, n_dof, extra_diagonal=tip)

    if params.rigid_root:  # node 0 clamped: w(0) = w'(0) = 0
        first = 2
        flexibility = _FlexibilityOperator(nodes, ei)
        free_stiffness = stiffness
    else:  # w(0) = 0, the root slope held by the spring
        first = 1
        flexibility = _SpringRootFlexibility(nodes, ei, params.root_stiffness)
        free_stiffness = stiffness + scipy.sparse.csc_matrix(
            ([params.root_stiffness], ([1], [1])), shape=(n_dof, n_dof))
    m_free = mass[first:, first:].tocsr()
    return nodes, ei, mass, stiffness, first, flexibility, m_free, free_stiffness


def _shapes_of(params, problem, found, n_modes):
    """The :class:`ClampedShapes` of an arm from its mesh problem and the eigenpairs found
    (None: not converged, the ARPACK fallback)."""
    nodes, ei, mass, stiffness, first, flexibility, m_free, free_stiffness = problem
    if found is None:  # pragma: no cover - not met on the supported meshes and modes
        found = _lowest_modes_arpack(free_stiffness[first:, first:].tocsc(), m_free,
                                     flexibility, n_modes)
    eigenvalues, vectors = found
    # re-normalise against M exactly
    vectors /= np.sqrt(np.einsum("ij,ij->j", vectors, m_free @ vectors))
    n_dof = mass.shape[0]
    nodal = np.zeros((n_dof, n_modes))
    nodal[first:] = vectors
    nodal *= np.sign(nodal[-2])  # tip deflection positive: a reproducible sign
    return ClampedShapes(nodes=nodes, nodal=nodal, omega=np.sqrt(eigenvalues),
                         mass=mass, stiffness=stiffness, element_stiffness=ei,
                         root_stiffness=params.root_stiffness)


def _compute_clamped_shapes(params, n_modes, n_elements):
    problem = _mesh_problem(params, n_elements)
    return _shapes_of(params, problem, _lowest_modes(problem[6], problem[5], n_modes), n_modes)


#: Arms whose eigen-solves run together (:func:`clamped_shapes_batch`): enough to spread
#: the cost of a numpy call, few enough for their Lanczos bases to stay in cache.
_BATCH_ARMS = 32


class _BatchMass:
    """``M @ v`` for the rows of ``v`` (arms, DOFs), each arm with its own matrix: the free
    mass blocks of arms on one mesh (one banded CSR pattern: a Hermite mesh couples the
    DOFs of neighbouring nodes only), as their seven diagonals. Each row's sum adds its
    terms in the order of the columns, as a CSR product of one arm does."""

    BAND = 3

    def __init__(self, matrices):
        first = matrices[0]
        n = first.shape[0]
        rows = np.repeat(np.arange(n), np.diff(first.indptr))
        offset = first.indices - rows
        if np.any(np.abs(offset) > self.BAND):  # pragma: no cover - a Hermite mesh is banded
            raise ValueError("the mass matrix is not banded")
        diagonals = np.zeros((2 * self.BAND + 1, len(matrices), n))
        diagonals[offset + self.BAND, :, rows] = np.stack(
            [m.data for m in matrices], axis=1)
        self.diagonals = diagonals
        self.n = n
        self._padded = np.zeros((len(matrices), n + 2 * self.BAND))

    def __matmul__(self, v):
        n, band = self.n, self.BAND
        padded = self._padded
        padded[:, band:band + n] = v
        out = self.diagonals[0] * padded[:, :n]
        for d in range(1, 2 * band + 1):
            out += self.diagonals[d] * padded[:, d:d + n]
        return out


class _BatchFlexibility:
    """:class:`_FlexibilityOperator` of arms on one clamped mesh (each with its own element
    stiffness) on rows ``(arms, DOFs)``: the arithmetic of one arm's solve, elementwise
    (the same terms in the same order), along the rows."""

    def __init__(self, nodes, element_stiffness):
        h = np.diff(nodes)
        inv_ei = 1.0 / np.asarray(element_stiffness, dtype=float)  # (arms, elements)
        self.terms = (h, h[1:], (0.5 * h) * inv_ei, (h * h) * inv_ei / 6.0)

    def solve(self, free_loads):
        """:meth:`_FlexibilityOperator.solve` of each row of ``free_loads`` (arms, DOFs)."""
        h, h_next, slope_gain, defl_gain = self.terms
        force, couple = free_loads[:, 0::2], free_loads[:, 1::2]
        shear = force[:, ::-1].cumsum(axis=1)[:, ::-1]
        step = couple.copy()
        step[:, :-1] += shear[:, 1:] * h_next
        m_right = step[:, ::-1].cumsum(axis=1)[:, ::-1]
        m_left = m_right + shear * h
        slope = ((m_left + m_right) * slope_gain).cumsum(axis=1)
        m_left *= 2.0
        m_left += m_right
        m_left *= defl_gain
        m_left[:, 1:] += slope[:, :-1] * h_next
        out = np.empty_like(free_loads)
        out[:, 0::2] = m_left.cumsum(axis=1)
        out[:, 1::2] = slope
        return out


def _lowest_modes_batch(mass, flexibility, n_modes, n_arms):
    """:func:`_lowest_modes` of ``n_arms`` arms at once (``mass`` a :class:`_BatchMass`,
    ``flexibility`` a :class:`_BatchFlexibility`): the same Lanczos recurrence from the same
    start vector, the same convergence test at the same steps, per arm; the sums over the
    mesh add the same terms in another order (round-off).

    Returns
    -------
    list of (lam, vectors) or None per arm, as :func:`_lowest_modes`.
    """
    n_free = mass.n
    max_steps = min(n_free - 1, 4 * n_modes + 40)
    basis = np.empty((n_arms, max_steps + 1, n_free))
    m_basis = np.empty_like(basis)
    alpha, beta = np.empty((max_steps, n_arms)), np.empty((max_steps, n_arms))
    v = flexibility.solve(mass @ np.ones((n_arms, n_free)))
    mv = mass @ v
    norm = np.sqrt(np.einsum("bi,bi->b", v, mv))[:, None]
    basis[:, 0], m_basis[:, 0] = v / norm, mv / norm
    check = max(n_modes + 8, 2 * n_modes)
    found = [None] * n_arms
    todo = list(range(n_arms))
    for k in range(max_steps):
        w = flexibility.solve(m_basis[:, k])
        alpha[k] = np.einsum("bi,bi->b", m_basis[:, k], w)
        for _ in range(2):  # full re-orthogonalisation, twice, as one arm's
            coef = np.matmul(m_basis[:, :k + 1], w[:, :, None])
            w -= np.matmul(coef.transpose(0, 2, 1), basis[:, :k + 1])[:, 0]
        mw = mass @ w
        norm = np.sqrt(np.maximum(np.einsum("bi,bi->b", w, mw), 0.0))
        beta[k] = norm
        m = k + 1
        if not np.all(norm > 0.0):  # pragma: no cover - an invariant subspace: not met here
            break
        basis[:, m], m_basis[:, m] = w / norm[:, None], mw / norm[:, None]
        if m < check:
            continue
        # the Ritz pairs of every arm still to converge: its n_modes largest (as
        # eigh_tridiagonal's select_range of _lowest_modes), from one stacked eigh
        tri = np.zeros((len(todo), m, m))
        diag = np.arange(m)
        tri[:, diag, diag] = alpha[:m, todo].T
        tri[:, diag[1:], diag[:-1]] = tri[:, diag[:-1], diag[1:]] = beta[:m - 1, todo].T
        mus, ss = np.linalg.eigh(tri)
        left = []
        for j, b in enumerate(todo):
            mu, s = mus[j, ::-1][:n_modes], ss[j][:, ::-1][:, :n_modes]
            if mu[-1] > 0 and np.all(norm[b] * np.abs(s[-1]) <= _EIG_TOL * mu[0]):
                found[b] = (1.0 / mu, basis[b, :m].T @ s)
            else:
                left.append(b)
        todo = left
        if not todo:
            break
        check = m + max(2, n_modes // 4)
    return found


def clamped_shapes_batch(params_seq, n_modes: int, n_elements: int = MESH_ELEMENTS):
    """:func:`clamped_shapes` of many arms, the eigen-solves of arms on one mesh together.

    Arms with the same geometry (beam length, patch edges: one mesh) and a clamped root
    solve their clamped eigenproblems in one Lanczos iteration over all of them, each
    with its own materials, payload and hub (the per-arm recurrence and convergence test
    of :func:`clamped_shapes`, vectorised over the arms): a study's drawn arms cost a
    fraction of one solve each. Others (a compliant root, a mesh of its own) are solved
    one by one. The shapes equal :func:`clamped_shapes` ``(params, n_modes)`` to round-off
    (the sums over the mesh add in another order).

    Parameters
    ----------
    params_seq : sequence of ArmParameters
    n_modes : int
        Number of modes, 1 to :data:`MAX_MODES`.
    n_elements : int, optional
        Approximate number of Hermite elements of the meshes.

    Returns
    -------
    list of ClampedShapes
        In the order of ``params_seq``.

    See Also
    --------
    clamped_shapes : one arm.

    Examples
    --------
    >>> p = ArmParameters.paper()
    >>> arms = [p, p.replace(tip_mass=0.05, tip_inertia=1e-5)]
    >>> batch = clamped_shapes_batch(arms, 3)
    >>> bool(np.allclose(batch[1].omega, clamped_shapes(arms[1], 3).omega, rtol=1e-12))
    True
    """
    params_seq = list(params_seq)
    n_modes, n_elements = int(n_modes), int(n_elements)
    problems = [_mesh_problem(p, n_elements) for p in params_seq]
    groups = {}
    for i, (p, prob) in enumerate(zip(params_seq, problems, strict=True)):
        nodes, m_free = prob[0], prob[6]
        key = (p.rigid_root, nodes.tobytes(), m_free.indptr.tobytes(),
               m_free.indices.tobytes()) if p.rigid_root else ("alone", i)
        groups.setdefault(key, []).append(i)
    out = [None] * len(params_seq)
    chunks = [members[i:i + _BATCH_ARMS] for members in groups.values()
              for i in range(0, len(members), _BATCH_ARMS)]
    for members in chunks:
        if len(members) == 1:
            i = members[0]
            out[i] = _shapes_of(params_seq[i], problems[i],
                                _lowest_modes(problems[i][6], problems[i][5], n_modes), n_modes)
            continue
        probs = [problems[i] for i in members]
        mass = _BatchMass([prob[6] for prob in probs])
        flex = _BatchFlexibility(probs[0][0], np.stack([prob[1] for prob in probs]))
        found = _lowest_modes_batch(mass, flex, n_modes, len(members))
        for i, prob, pair in zip(members, probs, found, strict=True):
            out[i] = _shapes_of(params_seq[i], prob, pair, n_modes)
    for shapes in out:
        for array in (shapes.nodes, shapes.nodal, shapes.omega, shapes.element_stiffness):
            array.setflags(write=False)
    return out


def patch_couplings(params: ArmParameters, shapes: ClampedShapes) -> dict:
    """The electromechanical coupling of every actuator and sensor patch, as a functional
    on the mesh DOFs (the one definition, used by the model and the robust projections).

    For a patch, the sum over the uniform segments it covers of its moment arm (patch
    mid-plane minus the segment's neutral axis) times the slope change over the
    segment, times ``polarity * e31 * width``: the generalised force per volt of an
    actuator is ``-nodal.T @ b`` (a moment couple at the segment edges, internal to the
    beam) and the short-circuit charge of a sensor per unit deflection ``c @ u``.

    Parameters
    ----------
    params : ArmParameters
    shapes : ClampedShapes
        The arm's mesh (every segment edge a node).

    Returns
    -------
    dict
        ``{name: ndarray of shape (2(N+1),)}`` for the actuator and sensor patches of
        :attr:`ArmParameters.patches` (passive ones have none), in their order.

    See Also
    --------
    loop_couplings : the PZT loop's channel from these.

    Examples
    --------
    >>> params = ArmParameters.paper()
    >>> couplings = patch_couplings(params, clamped_shapes(params, 1))
    >>> list(couplings), bool(couplings["actuator"][1] > 0)
    (['actuator', 'sensor'], True)
    """
    n_dof = shapes.mass.shape[0]
    segs = sections(params)
    out = {}
    for name, patch in params.patches.items():
        if params.patch_role(name) == "passive":
            continue
        coupling = np.zeros(n_dof)
        for seg in segs:
            if name in seg.moment_arms:
                arm_ = seg.moment_arms[name]
                coupling[2 * shapes.node_index(seg.end) + 1] += arm_
                coupling[2 * shapes.node_index(seg.start) + 1] -= arm_
        coupling *= patch.polarity * patch.e31 * patch.width
        out[name] = coupling
    return out


def loop_couplings(params: ArmParameters, shapes: ClampedShapes, couplings=None):
    """The PZT loop's actuator and sensor functionals under :attr:`ArmParameters.wiring`.

    ``actuator``: ``sum_i s_i b_i`` over the loop's actuator patches (one amplifier
    voltage on all of them, each connected with its sign ``s_i`` of
    :meth:`ArmParameters.wiring_signs`); ``sensor``: ``sum_j s_j c_j / sum_j C_j``, the
    open-circuit voltage of the sensor patches wired in parallel (their charges add,
    their capacitances add). With ``wiring = 'pair'`` these are the ``actuator`` patch's
    ``b`` and the ``sensor`` patch's ``c / C_p``. Zero vectors without such patches.

    Parameters
    ----------
    params : ArmParameters
    shapes : ClampedShapes
    couplings : dict, optional
        :func:`patch_couplings` of the same arm, if already computed.

    Returns
    -------
    actuator, sensor : ndarray, shape (2(N+1),)

    See Also
    --------
    smartbeam.FlexibleArm : ``B_pa = nodal.T @ actuator``, ``C_ps = sensor @ nodal``.

    Examples
    --------
    >>> params = ArmParameters.paper()
    >>> shapes = clamped_shapes(params, 1)
    >>> act, sen = loop_couplings(params, shapes)
    >>> bool(np.array_equal(act, patch_couplings(params, shapes)["actuator"]))
    True
    """
    couplings = patch_couplings(params, shapes) if couplings is None else couplings
    n_dof = shapes.mass.shape[0]
    signs = params.wiring_signs()
    patches = params.patches
    actuator = np.zeros(n_dof)
    for name in params.loop_actuators:
        actuator = actuator + signs[name] * couplings[name]
    sensor = np.zeros(n_dof)
    if params.loop_sensors:
        charge = np.zeros(n_dof)
        for name in params.loop_sensors:
            charge = charge + signs[name] * couplings[name]
        sensor = charge / sum(patches[name].capacitance for name in params.loop_sensors)
    return actuator, sensor
