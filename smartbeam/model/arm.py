"""Assumed-modes model of the smart single-link flexible arm (paper eq. 7).

Generalised coordinates are ``x = [theta, q_1, ..., q_n]``: the hub angle and
the amplitudes of the assumed modes w(x, t) = sum_j phi_j(x) q_j(t), with the
absolute transverse displacement u(x, t) = x theta + w(x, t) (y is the
through-thickness coordinate). Hamilton's
principle gives

    M x'' + D x' + K x = [tau; -B_pa v_pa],      v_ps = C_ps q,

with M and K from the kinetic and strain energies of the beam, patches and tip
mass, B_pa from the actuator's virtual work and C_ps from the sensor's charge
balance. See the theory page of the documentation for the derivation.

Truncation correction: the modes left out still respond quasi-statically to
both inputs. ``correction='static'`` (the default) adds their static response
as a feedthrough ``D`` of :meth:`FlexibleArm.linear_system`, taken from the
exact (elastic, inertia-relief) static flexibility of the stepped beam, so the
model's static gains are exact; see :attr:`FlexibleArm.D_residual`.
"""

from __future__ import annotations

import dataclasses
from functools import cached_property

import numpy as np
import scipy.linalg
import scipy.sparse.linalg

from .. import _validate
from .._lazy import control
from .._pickle import PicklesSystems, StateSpaceData
from ..exceptions import InputTypeError, SmartbeamError
from .parameters import ArmParameters
from .shapes import (
    MAX_MODES,
    ClampedShapes,
    clamped_shapes,
    clamped_shapes_batch,
    loop_couplings,
    patch_couplings,
)
from .truncation import RESIDUAL_INPUTS, RESIDUAL_OUTPUTS, truncation_report

__all__ = ["CORRECTIONS", "NORMALIZATIONS", "FlexibleArm"]

#: Supported normalisations of the assumed modes.
#: ``'mass'``: int rhoA phi^2 dx + m_tip phi(L)^2 = 1 (q in sqrt(kg) m; the
#: default, in which M_qq = I and the perturbation parameter eps is in seconds);
#: ``'tip'``: phi_j(L) = 1 (q_j is mode j's share of the tip deflection, in m).
NORMALIZATIONS = ("mass", "tip")

#: Truncation corrections of :class:`FlexibleArm`.
#: ``'static'``: feedthrough = static response of the modes left out (exact DC
#: gains; the default); ``'none'``: plain modal truncation (D = 0);
#: ``'inband'``: the constant that minimises the squared error of each channel
#: over ``[0, correction_bandwidth]`` (Moheimani, J. Vib. Acoust. 122, 2000).
CORRECTIONS = ("static", "none", "inband")


#: Left-out modes resolved individually by the in-band correction (beyond them
#: the in-band and static weights differ by less than (w_c / omega)^2 / 3).
_INBAND_EXTRA_MODES = 16


def _array_row(output, sensor_names):
    """Row of an output of :meth:`FlexibleArm.linear_system` in the array residual."""
    n_s = len(sensor_names)
    if output == "theta":
        return 0
    if output == "v_ps":
        return 1 + sensor_names.index("sensor")
    return n_s + (1 if output == "tip" else 2)


class FlexibleArm(PicklesSystems):
    """Linear assumed-modes model of the smart flexible arm.

    Parameters
    ----------
    params : ArmParameters
        Geometry, materials, hub, tip mass and patches.
    n_modes : int
        Number of assumed modes, 1 to 40. The assumed modes are the clamped-free
        modes of the patch-covered beam (with the tip mass), so 3 to 6 modes
        already give the first free-hub frequencies to 1e-4.
    correction : {'static', 'none', 'inband'}, optional
        Truncation correction of :meth:`linear_system` (see
        :data:`CORRECTIONS` and :attr:`D_residual`). Frequencies, mode
        shapes and the matrices M, K, B_pa, C_ps do not depend on it.
    normalization : {'mass', 'tip'}, optional
        Scaling of the assumed modes (see :data:`NORMALIZATIONS`). Physical
        responses do not depend on it; the modal coordinates and the
        perturbation parameter of :func:`smartbeam.split` do.
    correction_bandwidth : float, optional
        Band ``[0, w_c]`` [rad/s] of the ``'inband'`` correction; default the
        highest retained free-hub frequency. Must lie below the first mode left
        out. Ignored by the other corrections.

    Attributes
    ----------
    M, K, D : ndarray, shape (n+1, n+1)
        Mass, stiffness and damping matrices in the coordinates [theta, q].
    B_pa : ndarray, shape (n, 1)
        Actuator matrix of eq. (7): the modal forces are ``-B_pa * v_pa``.
        Zero if there is no actuator. With ``ArmParameters.wiring = 'parallel'`` the
        sum over every actuator patch, each with its wiring sign.
    C_ps : ndarray, shape (1, n)
        Sensor matrix of eq. (7): ``v_ps = C_ps q``. Zero if there is no sensor. With
        parallel wiring the sensor patches' summed charge over their summed capacitance.
    B : ndarray, shape (n+1, 2)
        Input matrix of ``M x'' + D x' + K x = B [tau, v_pa]``.
    torque_vector : ndarray, shape (n+1,)
        Generalised force of a unit hub torque (``[1, 0, ..., 0]``).
    tip_vector : ndarray, shape (n,)
        ``phi_j(L)``: tip deflection (hub frame) ``= tip_vector @ q``.
    D_residual : ndarray, shape (4, 2)
        Feedthrough of :meth:`linear_system`: rows :data:`RESIDUAL_OUTPUTS`
        (``theta, v_ps, tip, y_tip``), columns :data:`RESIDUAL_INPUTS`
        (``tau, v_pa``), in the outputs' units per N m or per V. With
        ``correction='static'`` it is the static response of the modes left
        out, ``sum_{j>n} c_j b_j^T / omega_j^2`` over the free-hub flexible
        modes, computed as ``static_gains('exact') - static_gains('truncated')``.
        The hub row ``theta`` is always zero (the encoder signal has no
        feedthrough); ``y_tip`` carries the full residual of the absolute tip
        (``L`` times the hub-angle residual plus the tip residual), so in the
        corrected model ``y_tip`` differs from ``L theta + tip`` by that
        ``L`` times hub-angle residual. Rows or columns of a missing sensor or
        actuator are zero. All zeros with ``correction='none'``.
    correction : str
        The correction in use.

    See Also
    --------
    smartbeam.split : two-time-scale (slow/fast) models from this one.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> arm = FlexibleArm(ArmParameters.paper(), n_modes=3)
    >>> arm.natural_frequencies().round(2)
    array([ 6.66, 24.74, 62.44])
    >>> sys = arm.linear_system()
    >>> sys.input_labels, sys.output_labels
    (['tau', 'v_pa'], ['theta', 'v_ps', 'tip'])
    >>> float(sys.D[1, 1]) == arm.feedthrough('v_ps', 'v_pa') > 0
    True
    >>> plain = FlexibleArm(ArmParameters.paper(), n_modes=3, correction="none")
    >>> bool(plain.linear_system().D.any())
    False
    """

    def __init__(self, params: ArmParameters, n_modes: int, correction: str = "static", *,
                 normalization: str = "mass", correction_bandwidth: float | None = None):
        if not isinstance(params, ArmParameters):
            raise InputTypeError(
                f"params must be an ArmParameters, got {type(params).__name__}"
            )
        n_modes, correction_bandwidth = _check_options(n_modes, correction,
                                                       correction_bandwidth, normalization)
        self._setup(params, n_modes, correction, correction_bandwidth, normalization, None)

    def _setup(self, params, n_modes, correction, correction_bandwidth, normalization, shapes):
        """The constructor's work on checked arguments; ``shapes``: the arm's
        :func:`clamped_shapes` if already computed (:meth:`many`), else None."""
        self.params = params
        self.n_modes = int(n_modes)
        self.normalization = normalization
        self.correction = correction
        try:
            self._shapes = clamped_shapes(params, self.n_modes) if shapes is None else shapes
            self._build()
            self._build_static_gains()
        except (np.linalg.LinAlgError, ArithmeticError, scipy.sparse.linalg.ArpackError) as err:
            raise SmartbeamError(
                f"FlexibleArm: the assumed-modes matrices of this arm cannot be built with "
                f"n_modes={self.n_modes} ({type(err).__name__}: {err}); the arm's stiffness "
                "and mass are too far apart for double precision: check the units of the "
                "beam and patch fields, or use fewer modes") from err
        self.correction_bandwidth = None
        if correction == "static":
            self.D_residual = self._static_residual(hub_row=False)
        elif correction == "none":
            self.D_residual = np.zeros((len(RESIDUAL_OUTPUTS), len(RESIDUAL_INPUTS)))
        else:
            self.D_residual = self._inband_residual(correction_bandwidth)
        self.D_residual.setflags(write=False)

    @classmethod
    def many(cls, params_seq, n_modes, correction="static", *, normalization="mass",
             correction_bandwidth=None):
        """``[FlexibleArm(p, n_modes, ...) for p in params_seq]``, the arms' clamped
        eigen-solves done together (:func:`~smartbeam.model.shapes.clamped_shapes_batch`):
        what a study builds for its drawn arms, at a fraction of the cost of one arm each.

        Each arm equals ``FlexibleArm(p, n_modes, ...)`` to round-off (its assumed modes are
        the same clamped modes, from the same iteration; the sums over the mesh add in
        another order).

        Parameters
        ----------
        params_seq : sequence of ArmParameters
        n_modes, correction, normalization, correction_bandwidth
            As for :class:`FlexibleArm`, the same for every arm.

        Returns
        -------
        list of FlexibleArm
            In the order of ``params_seq``.

        Raises
        ------
        InputTypeError, ValueError, SmartbeamError
            As :class:`FlexibleArm` would for the first arm that fails.

        Examples
        --------
        >>> from smartbeam import ArmParameters, FlexibleArm
        >>> p = ArmParameters.paper()
        >>> arms = FlexibleArm.many([p, p.replace(tip_mass=0.05)], 3)
        >>> one = FlexibleArm(p.replace(tip_mass=0.05), 3)
        >>> bool(np.allclose(arms[1].natural_frequencies(), one.natural_frequencies(),
        ...                  rtol=1e-12, atol=0))
        True
        """
        params_seq = list(params_seq)
        for i, params in enumerate(params_seq):
            if not isinstance(params, ArmParameters):
                raise InputTypeError(f"params_seq[{i}] must be an ArmParameters, got "
                                     f"{type(params).__name__}")
        n_modes, correction_bandwidth = _check_options(n_modes, correction,
                                                       correction_bandwidth, normalization)
        try:
            shapes = clamped_shapes_batch(params_seq, n_modes)
        except (np.linalg.LinAlgError, ArithmeticError, scipy.sparse.linalg.ArpackError):
            shapes = [None] * len(params_seq)  # one by one: the failing arm raises its error
        arms = []
        for params, shape in zip(params_seq, shapes, strict=True):
            arm = cls.__new__(cls)
            arm._setup(params, n_modes, correction, correction_bandwidth, normalization, shape)
            arms.append(arm)
        return arms

    # ------------------------------------------------------------------ build
    def _build(self):
        shapes: ClampedShapes = self._shapes
        params = self.params
        n = self.n_modes

        if self.normalization == "mass":
            scale = np.ones(n)
        else:  # 'tip'
            scale = 1.0 / shapes.nodal[-2]
        nodal = shapes.nodal * scale  # (dofs, n)
        self._basis = dataclasses.replace(shapes, nodal=nodal)

        # The rigid rotation y = x is a cubic, hence exact on the mesh.
        rigid = shapes.nodal_vector(shapes.nodes, np.ones_like(shapes.nodes))
        mass_fe = shapes.mass
        # M is symmetric: rigid' M nodal = (M rigid)' nodal (sparse @ dense products only;
        # a dense @ sparse product would transpose the sparse matrix each time)
        rigid_load = mass_fe @ rigid  # inertial load of a unit angular acceleration
        m_tt = params.hub_inertia + rigid @ rigid_load
        m_tq = rigid_load @ nodal
        m_qq = nodal.T @ (mass_fe @ nodal)
        m_qq = 0.5 * (m_qq + m_qq.T)
        # Exact Ritz integral from curvatures (see ClampedShapes.stiffness_gram):
        # the Rayleigh-Ritz upper bound then holds to round-off, whatever the
        # accuracy of the eigen-solve that produced the shapes.
        k_qq = shapes.stiffness_gram(nodal)

        self.M = np.block([[np.atleast_2d(m_tt), m_tq[None, :]],
                           [m_tq[:, None], m_qq]])
        self.K = np.zeros((n + 1, n + 1))
        self.K[1:, 1:] = k_qq

        # Piezo terms: sum over the uniform segments the patch covers of
        # (moment arm) x (slope change over the segment). Written as functionals
        # on the mesh DOFs (every segment edge is a node), so that they apply to
        # the assumed modes and to the exact static solution alike.
        couplings = patch_couplings(params, shapes)
        self._mesh_actuators = {n: v for n, v in couplings.items()
                                if params.patch_role(n) == "actuator"}
        self._mesh_sensors = {n: v / params.patches[n].capacitance
                              for n, v in couplings.items() if params.patch_role(n) == "sensor"}
        # the PZT loop's channel (B_pa = nodal.T @ this, C_ps = this @ nodal): the
        # actuator/sensor pair, or every patch wired in parallel (ArmParameters.wiring)
        self._mesh_actuator, self._mesh_sensor = loop_couplings(params, shapes, couplings)
        self.B_pa = (nodal.T @ self._mesh_actuator)[:, None]
        self.C_ps = (self._mesh_sensor @ nodal)[None, :]
        self.actuator_names = tuple(self._mesh_actuators)
        self.sensor_names = tuple(self._mesh_sensors)
        self.B_array = np.column_stack([nodal.T @ v for v in self._mesh_actuators.values()]) \
            if self._mesh_actuators else np.zeros((n, 0))
        self.C_array = np.vstack([v @ nodal for v in self._mesh_sensors.values()]) \
            if self._mesh_sensors else np.zeros((0, n))
        self._mesh_rigid_load = rigid_load

        self.tip_vector = nodal[-2].copy()
        self.torque_vector = np.zeros(n + 1)
        self.torque_vector[0] = 1.0
        self.B = np.zeros((n + 1, 2))
        self.B[0, 0] = 1.0
        self.B[1:, 1] = -self.B_pa[:, 0]

        # Free-hub modes from the q-equations with the hub eliminated exactly:
        # Mt q'' + K q = ..., Mt = M_qq - M_qt M_tq / M_tt (= H_qq^-1).
        self.hub_free_mass = m_qq - np.outer(m_tq, m_tq) / m_tt
        omega2, psi = scipy.linalg.eigh(k_qq, self.hub_free_mass)
        self._free_omega = np.sqrt(np.clip(omega2, 0.0, None))
        self._free_psi = psi  # Mt-orthonormal
        zeta = params.damping_ratios(self._free_omega)
        mt_psi = self.hub_free_mass @ psi
        d_qq = mt_psi @ np.diag(2.0 * zeta * self._free_omega) @ mt_psi.T
        self.D = np.zeros((n + 1, n + 1))
        self.D[1:, 1:] = 0.5 * (d_qq + d_qq.T)

    # ------------------------------------------------------ truncation residual
    @classmethod
    def _unchecked(cls, params, n_modes):
        """A plain-truncation model with more modes than MAX_MODES (internal: only its
        free modes are used, as the modes left out by a smaller model)."""
        arm = object.__new__(cls)
        arm.params, arm.n_modes, arm.normalization = params, int(n_modes), "mass"
        arm.correction = "none"
        arm._shapes = clamped_shapes(params, arm.n_modes)
        arm._build()
        return arm

    def output_rows(self):
        """Rows of the outputs :data:`RESIDUAL_OUTPUTS` (theta, v_ps, tip, y_tip) over the
        coordinates ``[theta, q]``, shape (4, n_modes + 1)."""
        n = self.n_modes
        rows = np.zeros((len(RESIDUAL_OUTPUTS), n + 1))
        rows[0, 0] = 1.0
        rows[1, 1:] = self.C_ps[0]
        rows[2, 1:] = self.tip_vector
        rows[3, 0] = self.params.beam.length
        rows[3, 1:] = self.tip_vector
        return rows

    def _build_static_gains(self):
        """Elastic static gains, exact (fine mesh) and of the truncated model."""
        m_tt = self.rigid_inertia
        length = self.params.beam.length
        # Exact: the clamped beam under the inertial load of the rigid angular
        # acceleration tau / M_tt (inertia relief), and under the actuator couple.
        u = self._shapes.static_deflection(
            np.column_stack([-self._mesh_rigid_load / m_tt, -self._mesh_actuator]))
        theta = -(self._mesh_rigid_load @ u) / m_tt  # no angular momentum of the deflection
        tip = u[-2]
        exact = np.vstack([theta, self._mesh_sensor @ u, tip, length * theta + tip])
        # Truncated model: the same loads on its own Ritz basis, K_qq q = f_q.
        q = np.linalg.solve(self.K_qq, np.column_stack([-self.M[1:, 0] / m_tt,
                                                        -self.B_pa[:, 0]]))
        x = np.vstack([-(self.M[0, 1:] @ q) / m_tt, q])
        self._static_gains = {"exact": exact, "truncated": self.output_rows() @ x}

    def _static_residual(self, hub_row):
        residual = self._static_gains["exact"] - self._static_gains["truncated"]
        if not hub_row:
            residual[0] = 0.0
        return residual

    def _inband_residual(self, bandwidth):
        """Moheimani's in-band optimal feedthrough over [0, w_c].

        Minimising int_0^w_c |G_left-out(jw) - D|^2 dw for the (undamped, real)
        response of the modes left out gives the mean
        ``sum_{j>n} R_j g(omega_j)``, ``g = ln((omega + w_c) / (omega - w_c)) /
        (2 w_c omega)``. Written as the exact static residual plus
        ``R_j (g - 1/omega_j^2)`` over the first left-out modes, whose residues
        R_j come from a larger model; the remaining terms are O((w_c/omega)^2).
        """
        n = self.n_modes
        w_c = float(self._free_omega[-1]) if bandwidth is None else float(bandwidth)
        big = FlexibleArm._unchecked(self.params, n + _INBAND_EXTRA_MODES)
        omega, vectors = big.free_modes()
        omega, vectors = omega[n:], vectors[:, n:]
        if w_c >= omega[0]:
            raise ValueError(
                f"correction_bandwidth must lie below the first mode left out, "
                f"{omega[0]:.6g} rad/s ({omega[0] / (2 * np.pi):.4g} Hz), got {w_c!r}"
            )
        outputs = big.output_rows() @ vectors  # (4, k)
        inputs = big.B.T @ vectors  # (2, k): [tau, v_pa] generalised forces
        g = np.log((omega + w_c) / (omega - w_c)) / (2.0 * w_c * omega)
        extra = np.einsum("ik,jk,k->ij", outputs, inputs, g - 1.0 / omega**2)
        residual = self._static_residual(hub_row=False) + extra
        residual[0] = 0.0
        self.correction_bandwidth = w_c
        return residual

    def static_gains(self, which="exact"):
        """Elastic static gains of every output/input pair.

        The static response with the rigid mode removed (inertia relief: under
        a constant hub torque the arm accelerates as a rigid body at
        ``tau / M_tt`` and deflects under its own inertial load; the actuator,
        internal to the beam, only deflects it). This is
        ``sum_j c_j b_j^T / omega_j^2`` over the free-hub flexible modes.

        Parameters
        ----------
        which : {'exact', 'truncated'}
            ``'exact'``: of the stepped beam, from the fine Hermite mesh (nodally
            exact for the piecewise-uniform beam, so exact to round-off);
            ``'truncated'``: of the n retained modes (the plain truncation).

        Returns
        -------
        ndarray, shape (4, 2)
            Rows :data:`RESIDUAL_OUTPUTS`, columns :data:`RESIDUAL_INPUTS`.
            The ``theta`` row is the hub angle relative to the rigid motion.

        Examples
        --------
        >>> from smartbeam import ArmParameters, FlexibleArm
        >>> arm = FlexibleArm(ArmParameters.paper(), 3)
        >>> exact, plain = arm.static_gains("exact"), arm.static_gains("truncated")
        >>> round(float(plain[1, 1] / exact[1, 1]), 3)        # v_pa -> v_ps, 3 modes
        0.808
        """
        if which not in ("exact", "truncated"):
            raise ValueError(f"which must be 'exact' or 'truncated', got {which!r}")
        return self._static_gains[which].copy()

    def feedthrough(self, output, input):
        """The entry of :attr:`D_residual` for one output/input pair.

        Parameters
        ----------
        output : {'theta', 'v_ps', 'tip', 'y_tip'}
        input : {'tau', 'v_pa'}

        Returns
        -------
        float
            In the output's unit per N m (``tau``) or per V (``v_pa``).
        """
        if output not in RESIDUAL_OUTPUTS:
            raise ValueError(f"output must be one of {RESIDUAL_OUTPUTS}, got {output!r}")
        if input not in RESIDUAL_INPUTS:
            raise ValueError(f"input must be one of {RESIDUAL_INPUTS}, got {input!r}")
        return float(self.D_residual[RESIDUAL_OUTPUTS.index(output),
                                     RESIDUAL_INPUTS.index(input)])

    def truncation_report(self, **kwargs):
        """What truncation to ``n_modes`` costs and what the correction recovers.

        Shorthand for :func:`smartbeam.model.truncation_report` ``(self, **kwargs)``;
        returns a :class:`~smartbeam.model.TruncationReport` (printable, and
        ``to_dict()`` for JSON).

        Examples
        --------
        >>> from smartbeam import ArmParameters, FlexibleArm
        >>> report = FlexibleArm(ArmParameters.paper(), 3).truncation_report(reference_modes=12)
        >>> print(str(report).splitlines()[0])
        Truncation report: 3 modes, correction 'static' (converged: 12 modes, static correction)
        """
        return truncation_report(self, **kwargs)

    # ------------------------------------------------------------- properties
    @property
    def has_actuator(self) -> bool:
        """True if the arm carries a PZT actuator."""
        return bool(self.params.loop_actuators)

    @property
    def has_sensor(self) -> bool:
        """True if the arm carries a PZT sensor."""
        return bool(self.params.loop_sensors)

    @property
    def rigid_inertia(self) -> float:
        """M_theta_theta: inertia of hub, beam, patches and tip mass about the axis [kg m^2]."""
        return float(self.M[0, 0])

    @property
    def M_qq(self):
        """Flexible block of the mass matrix."""
        return self.M[1:, 1:]

    @property
    def K_qq(self):
        """Flexible block of the stiffness matrix (positive definite)."""
        return self.K[1:, 1:]

    @property
    def D_qq(self):
        """Flexible block of the damping matrix."""
        return self.D[1:, 1:]

    # --------------------------------------------------------------- analysis
    def natural_frequencies(self):
        """Free-hub natural frequencies of the flexible modes [Hz], ascending.

        Returns
        -------
        ndarray, shape (n_modes,)
            The rigid-body mode (0 Hz) is not included.

        See Also
        --------
        clamped_frequencies : frequencies with the hub locked.
        """
        return self._free_omega / (2.0 * np.pi)

    def damping_ratios(self):
        """Damping ratio of each free-hub flexible mode (from
        :attr:`ArmParameters.modal_damping`), in the order of
        :meth:`natural_frequencies`."""
        return self.params.damping_ratios(self._free_omega)

    def clamped_frequencies(self):
        """Natural frequencies with the hub locked [Hz], ascending.

        These are also the zeros of the collocated transfer function tau -> theta.
        """
        omega2 = scipy.linalg.eigh(self.K_qq, self.M_qq, eigvals_only=True)
        return np.sqrt(np.clip(omega2, 0.0, None)) / (2.0 * np.pi)

    def free_modes(self):
        """Free-hub flexible modes as generalised-coordinate vectors.

        Returns
        -------
        omega : ndarray, shape (n,)
            Circular frequencies [rad/s].
        vectors : ndarray, shape (n+1, n)
            Columns [theta; q] of each mode, M-orthonormal.
        """
        psi = self._free_psi
        theta = -(self.M[0, 1:] @ psi) / self.M[0, 0]
        return self._free_omega.copy(), np.vstack([theta[None, :], psi])

    def shape_functions(self, x, derivative=0):
        """Assumed mode shapes phi_j (or derivatives) at positions x.

        Parameters
        ----------
        x : array_like
            Positions along the beam, in [0, L] [m].
        derivative : {0, 1, 2}, optional
            0 for phi, 1 for phi', 2 for phi''.

        Returns
        -------
        ndarray, shape (len(x), n_modes)
        """
        return self._basis.evaluate(x, derivative)

    def mode_shapes(self, x, hub="free"):
        """Physical mode shapes: absolute transverse displacement along the beam.

        Parameters
        ----------
        x : array_like
            Positions in [0, L] [m].
        hub : {'free', 'locked'}
            Free-hub vibration modes (absolute displacement x*theta + w) or
            hub-locked (clamped) modes.

        Returns
        -------
        ndarray, shape (len(x), n_modes)
            Each mode scaled to unit tip displacement.
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        phi = self.shape_functions(x)
        if hub == "free":
            _, vectors = self.free_modes()
            shapes = x[:, None] * vectors[0][None, :] + phi @ vectors[1:]
            tip = self.params.beam.length * vectors[0] + self.tip_vector @ vectors[1:]
        elif hub == "locked":
            _, vectors = scipy.linalg.eigh(self.K_qq, self.M_qq)
            shapes = phi @ vectors
            tip = self.tip_vector @ vectors
        else:
            raise ValueError(f"hub must be 'free' or 'locked', got {hub!r}")
        return shapes / tip

    # ----------------------------------------------------------- state space
    @cached_property
    def state_labels(self):
        """Names of the states: positions, then velocities."""
        coords = ["theta"] + [f"q{j + 1}" for j in range(self.n_modes)]
        return coords + [c + "_dot" for c in coords]

    def linear_system(self, *, name="arm", inputs=None, outputs=None, states=None,
                      absolute_tip=False, all_patches=False):
        """The full linear model as a python-control state-space system.

        States ``[theta, q1..qn, theta_dot, q1_dot..qn_dot]``; inputs ``tau``
        [N m] and ``v_pa`` [V] (if there is an actuator); outputs ``theta``
        [rad], ``v_ps`` [V] (if there is a sensor) and ``tip`` [m], the tip
        deflection in the hub frame.

        Parameters
        ----------
        name : str, optional
            System name.
        absolute_tip : bool, optional
            Also output ``y_tip`` = L theta + w(L) [m], the tip's transverse
            position in the inertial frame (small angles). tau -> y_tip is not
            collocated and is non-minimum phase.
        inputs, outputs, states : list of str, optional
            Override the signal names (same lengths as the defaults).
        all_patches : bool, optional
            Also an input ``v_pa_patchN`` [V] for every further actuator patch and an
            output ``v_ps_patchN`` [V] for every further sensor patch of
            ``ArmParameters.extra_patches`` (after the others), with the static
            correction of the modes left out (``'inband'`` uses the static one for
            them). Default False: the PZT loop's channel only (``v_pa``, ``v_ps``), the
            model the split, the design and the loops use. With
            ``ArmParameters.wiring = 'parallel'`` every patch is wired into that one
            channel and there are no further ones.

        Returns
        -------
        control.StateSpace
            ``D`` is the truncation correction :attr:`D_residual` restricted to
            the outputs and inputs present (zero with ``correction='none'``).
            With all arguments at their defaults the same (cached) object is
            returned on every call; python-control treats systems as immutable.

        See Also
        --------
        linear_data : the same model's matrices and names, without python-control.
        """
        return self.linear_data(name=name, inputs=inputs, outputs=outputs, states=states,
                                absolute_tip=absolute_tip, all_patches=all_patches).system()

    def linear_data(self, *, name="arm", inputs=None, outputs=None, states=None,
                    absolute_tip=False, all_patches=False):
        """:meth:`linear_system`'s matrices and signal names, without python-control.

        What numerical code reads of the model (a loop's plant: ``.A``, ``.B``, ``.C``,
        ``.D``, ``.output_labels``, ``.find_output``); ``.system()`` is the
        ``control.StateSpace`` :meth:`linear_system` returns.

        Parameters
        ----------
        name, inputs, outputs, states, absolute_tip, all_patches : optional
            As for :meth:`linear_system`.

        Returns
        -------
        smartbeam._pickle.StateSpaceData
            With all arguments at their defaults the same (cached) object on every call.

        Examples
        --------
        >>> from smartbeam import ArmParameters, FlexibleArm
        >>> arm = FlexibleArm(ArmParameters.paper(), 2)
        >>> data = arm.linear_data()
        >>> data.input_labels, data.output_labels, data.nstates
        (['tau', 'v_pa'], ['theta', 'v_ps', 'tip'], 6)
        >>> bool((data.system().A == data.A).all()) and data.system() is arm.linear_system()
        True
        """
        default = (name == "arm" and inputs is None and outputs is None and states is None
                   and not absolute_tip and not all_patches)
        if default and getattr(self, "_default_data", None) is not None:
            return self._default_data
        n = self.n_modes + 1
        m_inv = np.linalg.inv(self.M)
        a = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-m_inv @ self.K, -m_inv @ self.D]])
        in_cols = [0] + ([1] if self.has_actuator else [])
        b = np.vstack([np.zeros((n, len(in_cols))), m_inv @ self.B[:, in_cols]])
        rows = [np.r_[1.0, np.zeros(2 * n - 1)]]
        out_names = ["theta"]
        if self.has_sensor:
            rows.append(np.r_[0.0, self.C_ps[0], np.zeros(n)])
            out_names.append("v_ps")
        rows.append(np.r_[0.0, self.tip_vector, np.zeros(n)])
        out_names.append("tip")
        if absolute_tip:
            rows.append(np.r_[self.params.beam.length, self.tip_vector, np.zeros(n)])
            out_names.append("y_tip")
        c = np.vstack(rows)
        in_names = ["tau", "v_pa"][: len(in_cols)]
        d = self.D_residual[np.ix_([RESIDUAL_OUTPUTS.index(o) for o in out_names],
                                   [RESIDUAL_INPUTS.index(i) for i in in_names])]
        extra_in = [k for k, a in enumerate(self.actuator_names) if a != "actuator"]
        extra_out = [k for k, q in enumerate(self.sensor_names) if q != "sensor"]
        if not all_patches or self.params.wiring == "parallel":  # wired: one channel
            extra_in, extra_out = [], []
        if extra_in or extra_out:  # the further patches: one input / output each
            columns = -self.B_array[:, extra_in]
            b = np.hstack([b, np.vstack([np.zeros((n, len(extra_in))),
                                         m_inv[:, 1:] @ columns])])
            c = np.vstack([c, np.hstack([np.zeros((len(extra_out), 1)),
                                         self.C_array[extra_out],
                                         np.zeros((len(extra_out), n))])])
            # the slot channels keep D_residual (any correction); the others get the
            # static residual of the modes left out
            residual = self._array_residual()
            rows_d = [_array_row(o, self.sensor_names) for o in out_names]
            rows_d += [1 + k for k in extra_out]
            cols_d = [0] + ([1 + self.actuator_names.index("actuator")]
                            if self.has_actuator else [])
            cols_d += [1 + k for k in extra_in]
            full = residual[np.ix_(rows_d, cols_d)]
            full[:d.shape[0], :d.shape[1]] = d
            d = full
            in_names = in_names + [f"v_pa_{self.actuator_names[k]}" for k in extra_in]
            out_names = out_names + [f"v_ps_{self.sensor_names[k]}" for k in extra_out]
        data = StateSpaceData.from_parts(
            a, b, c, d, name=name,
            inputs=inputs if inputs is not None else in_names,
            outputs=outputs if outputs is not None else out_names,
            states=states if states is not None else self.state_labels,
        )
        if default:
            self._default_data = data
        return data

    def _array_residual(self):
        """Static residual of every patch channel: rows ``[theta, sensors..., tip,
        y_tip]`` (:attr:`sensor_names`), columns ``[tau, actuators...]``
        (:attr:`actuator_names`); zero with ``correction='none'``; the hub row zero."""
        n_s = len(self.sensor_names)
        if self.correction == "none":
            return np.zeros((n_s + 3, 1 + len(self.actuator_names)))
        m_tt = self.rigid_inertia
        length = self.params.beam.length
        loads = np.column_stack([-self._mesh_rigid_load / m_tt,
                                 *[-v for v in self._mesh_actuators.values()]])
        u = self._shapes.static_deflection(loads)
        theta = -(self._mesh_rigid_load @ u) / m_tt
        sens = np.array([v @ u for v in self._mesh_sensors.values()]).reshape(n_s, -1)
        exact = np.vstack([theta, sens, u[-2], length * theta + u[-2]])
        q = np.linalg.solve(self.K_qq, np.column_stack([-self.M[1:, 0] / m_tt,
                                                        -self.B_array]))
        theta_q = -(self.M[0, 1:] @ q) / m_tt
        tip = self.tip_vector @ q
        plain = np.vstack([theta_q, self.C_array @ q, tip, length * theta_q + tip])
        residual = exact - plain
        residual[0] = 0.0
        return residual

    def locked_system(self, *, name="arm_locked"):
        """The arm with its hub clamped (the clamped-free beam) as a state-space system.

        States ``[q1..qn, q1_dot..qn_dot]``; input ``v_pa`` [V]; outputs ``v_ps`` [V]
        (if there is a sensor) and ``tip`` [m]. The clamped beam's own modes get the
        damping ratios of :attr:`ArmParameters.modal_damping` (mode j of the clamped
        beam the ratio of mode j: the same material and joints, the hub held). With
        ``correction='static'`` or ``'inband'`` the feedthrough is the static response of
        the modes left out with the hub clamped (exact static gains); with ``'none'`` it
        is zero. This is the model of a tap test or a frequency response measured with
        the hub locked.

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ValueError
            If the arm has no actuator (a locked hub takes no torque).

        Examples
        --------
        >>> import numpy as np
        >>> from smartbeam import ArmParameters, FlexibleArm
        >>> arm = FlexibleArm(ArmParameters.paper(), 3)
        >>> locked = arm.locked_system()
        >>> locked.input_labels, locked.output_labels
        (['v_pa'], ['v_ps', 'tip'])
        >>> bool(np.allclose(locked.dcgain().ravel(), arm.locked_static_gains()))
        True
        """
        if not self.has_actuator:
            raise ValueError("locked_system: the arm has no actuator (input v_pa); with the "
                             "hub locked a torque does not move the arm")
        n = self.n_modes
        m_inv = np.linalg.inv(self.M_qq)
        omega2, phi = scipy.linalg.eigh(self.K_qq, self.M_qq)
        omega = np.sqrt(np.clip(omega2, 0.0, None))
        m_phi = self.M_qq @ phi
        d_qq = m_phi @ np.diag(2.0 * self.params.damping_ratios(omega) * omega) @ m_phi.T
        a = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-m_inv @ self.K_qq, -m_inv @ (0.5 * (d_qq + d_qq.T))]])
        b = np.vstack([np.zeros((n, 1)), -m_inv @ self.B_pa])
        rows, out_names = [], []
        if self.has_sensor:
            rows.append(np.r_[self.C_ps[0], np.zeros(n)])
            out_names.append("v_ps")
        rows.append(np.r_[self.tip_vector, np.zeros(n)])
        out_names.append("tip")
        c = np.vstack(rows)
        if self.correction == "none":
            d = np.zeros((len(out_names), 1))
        else:
            exact = self.locked_static_gains("exact")
            plain = self.locked_static_gains("truncated")
            keep = [0, 1] if self.has_sensor else [1]
            d = (exact - plain)[keep][:, None]
        states = [f"q{j + 1}" for j in range(n)] + [f"q{j + 1}_dot" for j in range(n)]
        return control.ss(a, b, c, d, name=name, inputs=["v_pa"], outputs=out_names,
                          states=states)

    def locked_static_gains(self, which="exact"):
        """Static ``[v_ps, tip]`` per actuator volt with the hub clamped.

        Parameters
        ----------
        which : {'exact', 'truncated'}
            ``'exact'``: of the stepped beam (fine mesh, exact to round-off);
            ``'truncated'``: of the n retained modes.

        Returns
        -------
        ndarray, shape (2,)
            ``v_ps`` [V/V] (0 without a sensor) and tip deflection [m/V].
        """
        if which == "exact":
            u = self._shapes.static_deflection(-self._mesh_actuator)
            return np.array([self._mesh_sensor @ u, u[-2]])
        if which == "truncated":
            q = np.linalg.solve(self.K_qq, -self.B_pa[:, 0])
            return np.array([self.C_ps[0] @ q, self.tip_vector @ q])
        raise ValueError(f"which must be 'exact' or 'truncated', got {which!r}")

    def __repr__(self):
        f = ", ".join(f"{v:.3f}" for v in self.natural_frequencies()[:3])
        return (f"FlexibleArm(n_modes={self.n_modes}, correction={self.correction!r}, "
                f"normalization={self.normalization!r}, "
                f"free-hub Hz=[{f}{', ...' if self.n_modes > 3 else ''}])")


def _check_options(n_modes, correction, correction_bandwidth, normalization):
    """The checked ``(n_modes, correction_bandwidth)`` of :class:`FlexibleArm` (and
    :meth:`FlexibleArm.many`); a bad option raises naming it and its allowed values."""
    n_modes = _validate.integer("n_modes", n_modes, low=1, high=MAX_MODES)
    if normalization not in NORMALIZATIONS:
        raise ValueError(
            f"normalization must be one of {NORMALIZATIONS}, got {normalization!r}"
        )
    if correction not in CORRECTIONS:
        raise ValueError(f"correction must be one of {CORRECTIONS}, got {correction!r}")
    correction_bandwidth = _validate.real(
        "correction_bandwidth", correction_bandwidth, low=0, low_open=True,
        allow_none=True, unit="[rad/s] (or None)")
    return n_modes, correction_bandwidth
