"""The plant engines of the batched kernel (:func:`smartbeam.loop.simulate_batch`).

:class:`ModalPlant` propagates many plants in their decoupled free-hub modes (one
complex multiply per flexible mode and step: the exact zero-order hold of each mode);
:class:`DensePlant` uses the loops' own discrete matrices
(:attr:`SampledLoop.step_layout`). Both give the six output rows of
:func:`output_rows` (theta, v_ps, tip, theta_dot, z_1, eps dz_1/dt).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DensePlant", "ModalPlant", "modal_data", "output_rows"]


def output_rows(loop):
    """Rows over the plant state of theta, v_ps, tip, theta_dot, z_1, eps dz_1/dt."""
    lay = loop.controller_layout  # its C: the plant rows need no zero-order hold
    n_p = lay.n_plant
    c_sig = lay.C
    plant = loop.plant
    n_q = plant.n_modes
    model = loop.model
    n = model.n_modes
    rows = np.zeros((6, n_p))
    rows[0] = c_sig[0, :n_p]
    rows[1] = c_sig[1, :n_p]
    rows[2] = c_sig[6, :n_p]
    rows[3, 1 + n_q] = 1.0
    k0 = model.arm.K_qq[0]
    rows[4, 1:1 + n] = k0
    rows[5, 2 + n_q:2 + n_q + n] = model.epsilon * k0
    return rows


def modal_data(loop, rtol=1e-9):
    """Decoupled modal form of a loop's plant, or None if the plant does not decouple."""
    plant = loop.plant
    free_modes = getattr(plant, "free_modes", None)
    if free_modes is None:
        return None
    m, k, d, b = (np.asarray(getattr(plant, name), dtype=float) for name in "MKDB")
    n1 = m.shape[0]
    if np.any(k[0] != 0) or np.any(d[0] != 0) or np.any(k[:, 0] != 0) or np.any(d[:, 0] != 0):
        return None
    _, vectors = free_modes()
    phi = np.column_stack([np.r_[1.0, np.zeros(n1 - 1)] / math.sqrt(m[0, 0]), vectors])
    mass = phi.T @ m @ phi
    stiff = phi.T @ k @ phi
    damp = phi.T @ d @ phi
    omega2 = np.diag(stiff).copy()
    c = np.diag(damp).copy()
    scale_k = max(np.max(np.abs(omega2)), 1.0)
    scale_d = max(np.max(np.abs(c)), 1e-300)
    off = ~np.eye(n1, dtype=bool)
    if (np.max(np.abs(mass - np.eye(n1))) > rtol
            or np.max(np.abs(stiff[off])) > rtol * scale_k
            or np.max(np.abs(damp[off])) > rtol * scale_d):
        return None
    omega2[0] = 0.0
    c[0] = 0.0
    omega = np.sqrt(np.clip(omega2[1:], 0.0, None))
    zeta = c[1:] / (2.0 * omega)
    if np.any(zeta >= 1.0) or np.any(omega <= 0):
        return None
    s = -zeta * omega + 1j * omega * np.sqrt(1.0 - zeta**2)
    dt = loop.dt
    lam = np.exp(s * dt)
    forces = phi.T @ b  # (n1, 2): modal forces of [tau, v_pa]
    # Z = 2 xi with x = v xi + conj(v xi), v = [1, s]: eta = Re Z, eta' = Re(s Z),
    # Z' = s Z + 2 f u / (s - conj(s)); exact ZOH over dt.
    f = float(loop.delay_samples)
    if f:  # the new command acts from t_k + f dt, the pending one before (delayed_zoh)
        rest = (1.0 - f) * dt
        zoh = np.expm1(s * rest) / s
        zoh_1 = np.exp(s * rest) * np.expm1(s * f * dt) / s
    else:
        zoh = np.expm1(s * dt) / s
        zoh_1 = np.zeros_like(zoh)
    beta = (zoh * 2.0 / (s - np.conj(s)))[:, None] * forces[1:]
    beta_1 = (zoh_1 * 2.0 / (s - np.conj(s)))[:, None] * forces[1:]
    rows = output_rows(loop)
    n_p = loop.controller_layout.n_plant
    gp = rows[:, :n1] @ phi  # (6, n1) on eta
    gv = rows[:, n1:n_p] @ phi  # on eta'
    gamma = gp[:, 1:] + gv[:, 1:] * s[None, :]
    rigid_out = np.column_stack([gp[:, 0], gv[:, 0]])
    f0 = forces[0]
    if f:
        rest, first = (1.0 - f) * dt, f * dt
        rigid_in = np.array([[0.5 * rest * rest * f0[0], 0.5 * rest * rest * f0[1]],
                             [rest * f0[0], rest * f0[1]]])
        # the pending command over (0, f dt): position gains (dt - s) per unit of time
        pos_1 = dt * first - 0.5 * first * first
        rigid_in_1 = np.array([[pos_1 * f0[0], pos_1 * f0[1]], [first * f0[0], first * f0[1]]])
    else:
        rigid_in = np.array([[0.5 * dt * dt * f0[0], 0.5 * dt * dt * f0[1]],
                             [dt * f0[0], dt * f0[1]]])
        rigid_in_1 = np.zeros((2, 2))
    # inverse transform of a plant state [x; x'] -> modal initial values
    to_modal = phi.T @ m
    return dict(lam=lam, beta=beta, gamma=gamma, rigid_out=rigid_out, rigid_in=rigid_in,
                to_modal=to_modal, s=s, n1=n1, beta_1=beta_1, rigid_in_1=rigid_in_1)


class ModalPlant:
    """Batched exact ZOH plant in decoupled modal coordinates."""

    def __init__(self, datas, dt):
        self.n_b = n_b = len(datas)
        n1 = datas[0]["n1"]
        self.m = m = n1 - 1
        self.dt = dt
        self.lam = np.ascontiguousarray(np.stack([d["lam"] for d in datas], axis=1))  # (m, B)
        beta = np.stack([d["beta"] for d in datas], axis=1)  # (m, B, 2)
        self.beta_tau = np.ascontiguousarray(beta[:, :, 0])
        self.beta_v = np.ascontiguousarray(beta[:, :, 1])
        self.use_v = bool(np.any(self.beta_v != 0))
        rigid_in = np.stack([d["rigid_in"] for d in datas], axis=-1)  # (2, 2, B)
        self.rp_tau, self.rp_v = rigid_in[0, 0].copy(), rigid_in[0, 1].copy()
        self.rv_tau, self.rv_v = rigid_in[1, 0].copy(), rigid_in[1, 1].copy()
        self.rigid_v = bool(np.any(self.rp_v != 0) or np.any(self.rv_v != 0))
        # a computation delay: the pending commands' terms (zero without one)
        beta_1 = np.stack([d["beta_1"] for d in datas], axis=1)  # (m, B, 2)
        self.beta_1_tau = np.ascontiguousarray(beta_1[:, :, 0])
        self.beta_1_v = np.ascontiguousarray(beta_1[:, :, 1])
        rigid_1 = np.stack([d["rigid_in_1"] for d in datas], axis=-1)  # (2, 2, B)
        self.rigid_1 = np.ascontiguousarray(rigid_1.reshape(4, n_b))  # rp_tau rp_v rv_tau rv_v
        self.delayed = bool(np.any(beta_1 != 0) or np.any(rigid_1 != 0))
        # interleaved output coefficients on the real view of Z: (6, m + 1, 2B)
        g = np.zeros((6, m + 1, n_b, 2))
        gamma = np.stack([d["gamma"] for d in datas], axis=-1)  # (6, m, B)
        g[:, :m, :, 0] = gamma.real
        g[:, :m, :, 1] = -gamma.imag
        rigid_out = np.stack([d["rigid_out"] for d in datas], axis=-1)  # (6, 2, B)
        g[:, m, :, 0] = rigid_out[:, 0]
        g[:, m, :, 1] = rigid_out[:, 1]
        self.g = g.reshape(6, m + 1, 2 * n_b)
        self.to_modal = [d["to_modal"] for d in datas]
        self.s = [d["s"] for d in datas]
        self.z = np.zeros((m + 1, n_b), dtype=complex)  # row m: rigid pos + 1j vel
        self.zr = self.z.view(float)  # (m + 1, 2B)
        self._tmp = np.empty((m, n_b), dtype=complex)
        self._tmp_b = np.empty(n_b)
        self._y2 = np.empty((6, 2 * n_b))

    def set_state(self, x_p):
        """x_p: (B, n_p) physical plant states."""
        n1 = self.m + 1
        for b in range(self.n_b):
            eta = self.to_modal[b] @ x_p[b, :n1]
            eta_dot = self.to_modal[b] @ x_p[b, n1:]
            s = self.s[b]
            zf = eta[1:] + 1j * (s.real * eta[1:] - eta_dot[1:]) / s.imag
            self.z[:self.m, b] = zf
            self.z[self.m, b] = eta[0] + 1j * eta_dot[0]

    def zero_runs(self, mask):
        self.z[:, mask] = 0.0

    raw_width = 2  # raw outputs hold (real, imaginary) partial sums per run

    def outputs_raw(self, raw):
        """Partial sums of the 6 output rows of the current state, raw (6, 2B)."""
        np.einsum("ijk,jk->ik", self.g, self.zr, out=raw)

    @staticmethod
    def first_two(raw, out):
        """theta and v_ps from one step's raw outputs into out (2, B)."""
        np.add(raw[0:2, 0::2], raw[0:2, 1::2], out=out)

    @staticmethod
    def finish(raw_block):
        """Output rows (n, 6, B) from a block of raw outputs (n, 6, 2B); row 1 (v_ps) is
        not needed after the step and left at zero."""
        n, rows, width = raw_block.shape
        out = np.zeros((n, rows, width // 2))
        np.add(raw_block[:, :1, 0::2], raw_block[:, :1, 1::2], out=out[:, :1])
        np.add(raw_block[:, 2:, 0::2], raw_block[:, 2:, 1::2], out=out[:, 2:])
        return out

    def step(self, u_tau, v, u_tau_1=None, v_1=None):
        """One step; ``u_tau_1, v_1`` the pending commands of a computation delay (the
        pending torque plus the step's disturbance)."""
        m = self.m
        zf = self.z[:m]
        tmp = self._tmp
        np.multiply(zf, self.lam, out=zf)
        np.multiply(self.beta_tau, u_tau, out=tmp)
        np.add(zf, tmp, out=zf)
        if self.use_v:
            np.multiply(self.beta_v, v, out=tmp)
            np.add(zf, tmp, out=zf)
        if self.delayed:  # the pending commands, over the first part of the step
            np.multiply(self.beta_1_tau, u_tau_1, out=tmp)
            np.add(zf, tmp, out=zf)
            np.multiply(self.beta_1_v, v_1, out=tmp)
            np.add(zf, tmp, out=zf)
        pos = self.zr[m, 0::2]
        vel = self.zr[m, 1::2]
        tb = self._tmp_b
        np.multiply(vel, self.dt, out=tb)
        np.add(pos, tb, out=pos)
        if self.delayed:
            rp_t, rp_v, rv_t, rv_v = self.rigid_1
            pos += rp_t * u_tau_1 + rp_v * v_1
            vel += rv_t * u_tau_1 + rv_v * v_1
        np.multiply(u_tau, self.rp_tau, out=tb)
        np.add(pos, tb, out=pos)
        np.multiply(u_tau, self.rv_tau, out=tb)
        np.add(vel, tb, out=vel)
        if self.rigid_v:
            np.multiply(v, self.rp_v, out=tb)
            np.add(pos, tb, out=pos)
            np.multiply(v, self.rv_v, out=tb)
            np.add(vel, tb, out=vel)


class DensePlant:
    """Batched plant from the loops' own discrete matrices."""

    def __init__(self, loops):
        n_p = loops[0].step_layout.n_plant
        self.n_b = len(loops)
        phi = np.stack([lp.step_layout.A[:n_p, :n_p] for lp in loops])
        gam = np.stack([lp.step_layout.B[:n_p, :3] for lp in loops])
        lay = loops[0].step_layout
        self.delayed = lay.n_delay > 0  # then also the pending [tau, v_pa]'s columns
        parts = [phi, gam]
        if self.delayed:
            parts.append(np.stack([lp.step_layout.A[:n_p, lp.step_layout.delay]
                                   for lp in loops]))
        self.a = np.concatenate(parts, axis=2)  # (B, n_p, n_p + 3 (+ 2))
        self.c = np.stack([output_rows(lp) for lp in loops])  # (B, 6, n_p)
        self.x = np.zeros((n_p + 3 + 2 * self.delayed, self.n_b))  # x_p, tau, d, v (, pending)
        self.n_p = n_p
        self._new = np.empty((n_p, self.n_b))

    def set_state(self, x_p):
        self.x[:self.n_p] = x_p.T

    def zero_runs(self, mask):
        self.x[:, mask] = 0.0

    raw_width = 1

    def outputs_raw(self, raw):
        np.einsum("bij,jb->ib", self.c, self.x[:self.n_p], out=raw)

    @staticmethod
    def first_two(raw, out):
        np.copyto(out, raw[0:2])

    @staticmethod
    def finish(raw_block):
        return raw_block

    def step(self, tau, d, v, tau_1=None, v_1=None):
        """One step; ``tau_1, v_1`` the pending commands of a computation delay."""
        self.x[self.n_p] = tau
        self.x[self.n_p + 1] = d
        self.x[self.n_p + 2] = v
        if self.delayed:
            self.x[self.n_p + 3] = tau_1
            self.x[self.n_p + 4] = v_1
        np.einsum("bij,jb->ib", self.a, self.x, out=self._new)
        self.x[:self.n_p] = self._new
