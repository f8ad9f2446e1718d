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
"""

from __future__ import annotations

import dataclasses
from functools import cached_property

import control
import numpy as np
import scipy.linalg

from .parameters import ArmParameters
from .shapes import MAX_MODES, ClampedShapes, clamped_shapes, sections

__all__ = ["NORMALIZATIONS", "FlexibleArm"]

#: Supported normalisations of the assumed modes.
#: ``'mass'``: int rhoA phi^2 dx + m_tip phi(L)^2 = 1 (q in sqrt(kg) m; the
#: default, in which M_qq = I and the perturbation parameter eps is in seconds);
#: ``'tip'``: phi_j(L) = 1 (q_j is mode j's share of the tip deflection, in m).
NORMALIZATIONS = ("mass", "tip")


class FlexibleArm:
    """Linear assumed-modes model of the smart flexible arm.

    Parameters
    ----------
    params : ArmParameters
        Geometry, materials, hub, tip mass and patches.
    n_modes : int
        Number of assumed modes, 1 to 40. The assumed modes are the clamped-free
        modes of the patch-covered beam (with the tip mass), so 3 to 6 modes
        already give the first free-hub frequencies to 1e-4.
    normalization : {'mass', 'tip'}, optional
        Scaling of the assumed modes (see :data:`NORMALIZATIONS`). Physical
        responses do not depend on it; the modal coordinates and the
        perturbation parameter of :func:`smartbeam.split` do.

    Attributes
    ----------
    M, K, D : ndarray, shape (n+1, n+1)
        Mass, stiffness and damping matrices in the coordinates [theta, q].
    B_pa : ndarray, shape (n, 1)
        Actuator matrix of eq. (7): the modal forces are ``-B_pa * v_pa``.
        Zero if there is no actuator.
    C_ps : ndarray, shape (1, n)
        Sensor matrix of eq. (7): ``v_ps = C_ps q``. Zero if there is no sensor.
    B : ndarray, shape (n+1, 2)
        Input matrix of ``M x'' + D x' + K x = B [tau, v_pa]``.
    torque_vector : ndarray, shape (n+1,)
        Generalised force of a unit hub torque (``[1, 0, ..., 0]``).
    tip_vector : ndarray, shape (n,)
        ``phi_j(L)``: tip deflection (hub frame) ``= tip_vector @ q``.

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
    """

    def __init__(self, params: ArmParameters, n_modes: int, *, normalization: str = "mass"):
        if not isinstance(params, ArmParameters):
            raise ValueError(
                f"params must be an ArmParameters, got {type(params).__name__}"
            )
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) \
                or not 1 <= n_modes <= MAX_MODES:
            raise ValueError(
                f"n_modes must be an integer from 1 to {MAX_MODES}, got {n_modes!r}"
            )
        if normalization not in NORMALIZATIONS:
            raise ValueError(
                f"normalization must be one of {NORMALIZATIONS}, got {normalization!r}"
            )
        self.params = params
        self.n_modes = int(n_modes)
        self.normalization = normalization
        self._shapes = clamped_shapes(params, self.n_modes)
        self._build()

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
        m_tt = params.hub_inertia + rigid @ mass_fe @ rigid
        m_tq = rigid @ mass_fe @ nodal
        m_qq = nodal.T @ mass_fe @ nodal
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
        # (moment arm) x (slope change over the segment).
        self.B_pa = np.zeros((n, 1))
        self.C_ps = np.zeros((1, n))
        segs = sections(params)
        for name, patch in params.patches.items():
            coupling = np.zeros(n)
            for seg in segs:
                if name in seg.moment_arms:
                    slope_change = self.shape_functions([seg.end, seg.start], derivative=1)
                    coupling += seg.moment_arms[name] * (slope_change[0] - slope_change[1])
            coupling *= patch.polarity * patch.e31 * patch.width
            if name == "actuator":
                self.B_pa[:, 0] = coupling
            else:
                self.C_ps[0, :] = coupling / patch.capacitance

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
        zeta = params.modal_damping
        mt_psi = self.hub_free_mass @ psi
        d_qq = mt_psi @ np.diag(2.0 * zeta * self._free_omega) @ mt_psi.T
        self.D = np.zeros((n + 1, n + 1))
        self.D[1:, 1:] = 0.5 * (d_qq + d_qq.T)

    # ------------------------------------------------------------- properties
    @property
    def has_actuator(self) -> bool:
        """True if the arm carries a PZT actuator."""
        return self.params.actuator is not None

    @property
    def has_sensor(self) -> bool:
        """True if the arm carries a PZT sensor."""
        return self.params.sensor is not None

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
                      absolute_tip=False):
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

        Returns
        -------
        control.StateSpace
            With all arguments at their defaults the same (cached) object is
            returned on every call; python-control treats systems as immutable.
        """
        default = (name == "arm" and inputs is None and outputs is None and states is None
                   and not absolute_tip)
        if default and getattr(self, "_default_system", None) is not None:
            return self._default_system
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
        d = np.zeros((c.shape[0], b.shape[1]))
        in_names = ["tau", "v_pa"][: len(in_cols)]
        system = control.ss(
            a, b, c, d, name=name,
            inputs=inputs if inputs is not None else in_names,
            outputs=outputs if outputs is not None else out_names,
            states=states if states is not None else self.state_labels,
        )
        if default:
            self._default_system = system
        return system

    def __repr__(self):
        f = ", ".join(f"{v:.3f}" for v in self.natural_frequencies()[:3])
        return (f"FlexibleArm(n_modes={self.n_modes}, normalization={self.normalization!r}, "
                f"free-hub Hz=[{f}{', ...' if self.n_modes > 3 else ''}])")
