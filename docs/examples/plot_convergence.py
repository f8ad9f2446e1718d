"""
Convergence of the assumed-mode model against the exact solution
================================================================

The assumed-mode model is a Rayleigh-Ritz approximation, so each free-hub
frequency is an **upper bound** of the exact one and falls as modes are added
(see :ref:`theory-ritz`). For a uniform beam on a free hub the exact
frequencies are known, and we can watch this happen.
"""

# %%
# The exact solution for the bare beam
# ------------------------------------
# Remove the PZT patches and the beam is uniform. Its free-hub frequencies are
# :math:`\omega = (\lambda/L)^2\sqrt{EI/\rho A}`, with :math:`\lambda` the roots
# of :math:`\eta\lambda^3(1 + \cos\lambda\cosh\lambda) = \cos\lambda\sinh\lambda
# - \sin\lambda\cosh\lambda`, :math:`\eta = I_h/(\rho A L^3)`. Dividing by
# :math:`\cosh\lambda` keeps the function of order one, so a sign-change scan
# plus :func:`scipy.optimize.brentq` finds the roots to machine precision.
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import brentq

import smartbeam

params = smartbeam.ArmParameters.paper().replace(actuator=None, sensor=None)
beam = params.beam
eta = params.hub_inertia / (beam.mass_per_length * beam.length**3)


def characteristic(lam):
    lhs = eta * lam**3 * (1 + np.cos(lam) * np.cosh(lam))
    return (lhs - (np.cos(lam) * np.sinh(lam) - np.sin(lam) * np.cosh(lam))) / np.cosh(lam)


grid = np.linspace(0.5, 12.0, 2000)
values = characteristic(grid)
roots = [brentq(characteristic, a, b) for a, b, fa, fb
         in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True) if fa * fb < 0]
scale = np.sqrt(beam.bending_stiffness / beam.mass_per_length) / beam.length**2
exact = np.array(roots[:3]) ** 2 * scale / (2 * np.pi)
print("lambda:", np.round(roots[:3], 5))
print("exact free-hub frequencies [Hz]:", np.round(exact, 4))

# %%
# Frequencies against the number of modes
# ---------------------------------------
# Build the model with 1 to 20 assumed modes and compare. The relative error
# is positive for every mode and every size (the Rayleigh-Ritz upper bound)
# and falls monotonically, by about one decade per added mode at first. It
# levels off near 1e-10, the accuracy of the finite-element solve that
# supplies the clamped-free shape functions.
sizes = np.arange(1, 21)
freqs = np.full((sizes.size, 3), np.nan)
for i, n in enumerate(sizes):
    f = smartbeam.FlexibleArm(params, int(n)).natural_frequencies()[:3]
    freqs[i, : f.size] = f
error = (freqs - exact) / exact
print("smallest relative error:", np.nanmin(error))

fig, (ax_f, ax_e) = plt.subplots(1, 2, figsize=(9, 3.6), layout="constrained")
for j in range(3):
    line, = ax_f.plot(sizes, freqs[:, j] / exact[j], "o-", ms=3, label=f"mode {j + 1}")
    ax_e.semilogy(sizes, error[:, j], "o-", ms=3, color=line.get_color())
ax_f.axhline(1.0, color="k", lw=0.8, ls="--", label="exact")
ax_f.set(xlabel="number of assumed modes", ylabel="model / exact frequency",
         title="Free-hub frequencies (bare beam)", ylim=(0.9995, 1.0012))
ax_f.legend()
ax_e.set(xlabel="number of assumed modes", ylabel="relative error (model - exact) / exact",
         title="Rayleigh-Ritz error, always > 0")
ax_e.grid(True, which="both", alpha=0.3)
plt.show()
