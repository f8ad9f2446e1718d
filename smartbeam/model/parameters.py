"""Physical parameters of the smart flexible arm (SI units throughout).

The arm is a thin uniform beam clamped to a motor hub, with a PZT actuator
patch and a PZT sensor patch bonded to its faces. :class:`ArmParameters` holds
everything the model needs; :meth:`ArmParameters.paper` returns Table 1 of the
paper plus documented choices for what the paper leaves out.

All classes are frozen dataclasses: change a value with
:func:`dataclasses.replace`, which re-validates it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

__all__ = ["ArmParameters", "Beam", "PiezoPatch"]

_PATCH_NAMES = ("actuator", "sensor")


def _check_positive(owner, name, value, *, allow_zero=False, upper=None):
    """Raise ValueError unless value is a finite real number in the allowed range."""
    qualified = f"{owner}.{name}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(
                f"{qualified} must be a real number, got {value!r}"
            ) from None
    bound = ">= 0" if allow_zero else "> 0"
    if upper is not None:
        bound += f" and <= {upper:g}"
    if not math.isfinite(value):
        raise ValueError(f"{qualified} must be finite and {bound}, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero) or (upper is not None and value > upper):
        raise ValueError(f"{qualified} must be {bound}, got {value!r}")


@dataclass(frozen=True)
class Beam:
    """Uniform Euler-Bernoulli beam (the link).

    Parameters
    ----------
    length : float
        Length L [m].
    width : float
        Width b [m].
    thickness : float
        Thickness t_b [m].
    youngs_modulus : float
        Young's modulus E_b [Pa].
    density : float
        Mass density rho_b [kg/m^3].

    Examples
    --------
    >>> beam = Beam(length=1.0, width=0.05, thickness=0.004,
    ...             youngs_modulus=76e9, density=2840.0)
    >>> round(beam.mass_per_length, 3)
    0.568
    """

    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float

    def __post_init__(self):
        for name in ("length", "width", "thickness", "youngs_modulus", "density"):
            _check_positive("Beam", name, getattr(self, name))
        if self.thickness >= self.width:
            raise ValueError(
                f"Beam.thickness must be < Beam.width (a thin strip bending about its "
                f"weak axis), got thickness={self.thickness!r}, width={self.width!r}"
            )

    @property
    def mass_per_length(self) -> float:
        """rho_b * b * t_b [kg/m]."""
        return self.density * self.width * self.thickness

    @property
    def bending_stiffness(self) -> float:
        """E_b * b * t_b^3 / 12 [N m^2]."""
        return self.youngs_modulus * self.width * self.thickness**3 / 12.0

    @property
    def inertia_about_root(self) -> float:
        """Rigid-body inertia of the bare beam about the hub axis, rho A L^3 / 3 [kg m^2]."""
        return self.mass_per_length * self.length**3 / 3.0


@dataclass(frozen=True)
class PiezoPatch:
    """A PZT patch bonded to one face of the beam.

    Parameters
    ----------
    start : float
        Distance of the patch's inner edge from the hub, x_p [m], ``>= 0``.
    length : float
        Patch length L_p [m].
    width : float
        Patch width w_p [m], at most the beam width.
    thickness : float
        Patch thickness t_p [m].
    youngs_modulus : float
        Short-circuit modulus c11^E of the PZT [Pa].
    density : float
        Mass density [kg/m^3].
    d31 : float
        Piezoelectric strain constant [m/V]; negative for PZT (a field along
        the poling direction makes the patch contract). ``e31 = d31 * E_p``.
    permittivity : float
        Permittivity eps33 of the PZT [F/m]; sets the patch capacitance
        ``C_p = eps33 * w_p * L_p / t_p``.
    face : {'top', 'bottom'}
        Face of the beam the patch is bonded to (top is +y).
    polarity : {+1, -1}
        +1 if the patch is poled along +y, -1 if poled along -y. The voltage is
        counted positive when its field points along +y (the electrode nearer
        -y at the higher potential); for polarity +1 that is the poling
        direction. A bottom sensor poled like the top actuator (+1) reads the
        opposite sign of a top one; reversing its poling (-1) flips its reading.

    Examples
    --------
    >>> patch = ArmParameters.paper().actuator
    >>> round(patch.e31, 3)
    -6.93
    >>> round(patch.capacitance * 1e9, 1)   # nF
    200.0
    """

    start: float
    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float
    d31: float
    permittivity: float
    face: str = "top"
    polarity: int = 1

    def __post_init__(self):
        _check_positive("PiezoPatch", "start", self.start, allow_zero=True)
        for name in ("length", "width", "thickness", "youngs_modulus", "density",
                     "permittivity"):
            _check_positive("PiezoPatch", name, getattr(self, name))
        if isinstance(self.d31, bool) or not isinstance(self.d31, (int, float)) \
                or not math.isfinite(self.d31) or self.d31 == 0:
            raise ValueError(
                f"PiezoPatch.d31 must be a finite non-zero number [m/V], got {self.d31!r}"
            )
        if self.face not in ("top", "bottom"):
            raise ValueError(f"PiezoPatch.face must be 'top' or 'bottom', got {self.face!r}")
        if self.polarity not in (1, -1) or isinstance(self.polarity, bool):
            raise ValueError(f"PiezoPatch.polarity must be +1 or -1, got {self.polarity!r}")

    @property
    def end(self) -> float:
        """Outer edge x_p + L_p [m]."""
        return self.start + self.length

    @property
    def e31(self) -> float:
        """Piezoelectric stress constant e31 = d31 * E_p [C/m^2]."""
        return self.d31 * self.youngs_modulus

    @property
    def capacitance(self) -> float:
        """Patch capacitance C_p = eps33 w_p L_p / t_p [F]."""
        return self.permittivity * self.width * self.length / self.thickness


def _paper_patch(face: str) -> PiezoPatch:
    return PiezoPatch(
        start=0.0, length=0.2, width=0.05, thickness=0.75e-3,
        youngs_modulus=63e9, density=7600.0, d31=-110e-12, permittivity=1.5e-8,
        face=face, polarity=1,
    )


@dataclass(frozen=True)
class ArmParameters:
    """Everything the model of the smart flexible arm needs, in SI units.

    Parameters
    ----------
    beam : Beam
        The flexible link.
    hub_inertia : float
        Moment of inertia I_h of the motor hub about its axis [kg m^2], ``> 0``.
    tip_mass : float, optional
        Payload mass at the beam tip [kg], ``>= 0`` (default 0), lumped at
        x = L.
    tip_inertia : float, optional
        Rotary inertia of the payload about its own centre of mass, which sits
        at the tip [kg m^2], ``>= 0`` (default 0). It is carried by the tip
        slope: kinetic energy ``1/2 tip_inertia (d/dt [theta + w'(L)])^2``, so it
        adds ``tip_inertia`` to the rigid-body inertia and lowers the flexible
        frequencies. The payload's centre of mass is at the tip; an offset
        payload (centre beyond x = L) is not modelled.
    actuator : PiezoPatch or None
        The PZT actuator patch (input ``v_pa``); None for no actuator.
    sensor : PiezoPatch or None
        The PZT sensor patch (output ``v_ps``); None for no sensor.
    modal_damping : float, optional
        Viscous damping ratio zeta given to every flexible free-hub mode,
        ``0 <= zeta < 1``.
    torque_limit : float, optional
        Saturation of the hub torque [N m], ``> 0``.
    voltage_limit : float, optional
        Saturation of the actuator voltage [V], ``> 0``.

    See Also
    --------
    smartbeam.FlexibleArm : the assumed-modes model built from these parameters.

    Examples
    --------
    >>> import dataclasses
    >>> params = ArmParameters.paper()
    >>> heavy = dataclasses.replace(params, tip_mass=0.1)
    >>> heavy.tip_mass
    0.1
    >>> dataclasses.replace(params, hub_inertia=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: ArmParameters.hub_inertia must be > 0, got -1.0
    """

    beam: Beam
    hub_inertia: float
    tip_mass: float = 0.0
    tip_inertia: float = 0.0
    actuator: PiezoPatch | None = None
    sensor: PiezoPatch | None = None
    modal_damping: float = 0.005
    torque_limit: float = 5.0
    voltage_limit: float = 200.0

    def __post_init__(self):
        if not isinstance(self.beam, Beam):
            raise ValueError(f"ArmParameters.beam must be a Beam, got {type(self.beam).__name__}")
        _check_positive("ArmParameters", "hub_inertia", self.hub_inertia)
        _check_positive("ArmParameters", "tip_mass", self.tip_mass, allow_zero=True)
        _check_positive("ArmParameters", "tip_inertia", self.tip_inertia, allow_zero=True)
        _check_positive("ArmParameters", "modal_damping", self.modal_damping, allow_zero=True,
                        upper=0.999)
        _check_positive("ArmParameters", "torque_limit", self.torque_limit)
        _check_positive("ArmParameters", "voltage_limit", self.voltage_limit)
        length = self.beam.length
        for name in _PATCH_NAMES:
            patch = getattr(self, name)
            if patch is None:
                continue
            if not isinstance(patch, PiezoPatch):
                raise ValueError(
                    f"ArmParameters.{name} must be a PiezoPatch or None, "
                    f"got {type(patch).__name__}"
                )
            if patch.end > length * (1 + 1e-12):
                raise ValueError(
                    f"ArmParameters.{name} runs past the tip: start + length = "
                    f"{patch.end!r} m, allowed range [0, beam.length = {length!r} m]"
                )
            if patch.width > self.beam.width * (1 + 1e-12):
                raise ValueError(
                    f"ArmParameters.{name}.width must be <= beam.width = "
                    f"{self.beam.width!r} m, got {patch.width!r}"
                )
        act, sen = self.actuator, self.sensor
        if act is not None and sen is not None and act.face == sen.face:
            overlap = min(act.end, sen.end) - max(act.start, sen.start)
            if overlap > 1e-12 * length:
                raise ValueError(
                    f"ArmParameters.actuator and ArmParameters.sensor overlap on the "
                    f"{act.face} face over {overlap:g} m; put them on opposite faces or "
                    f"at disjoint positions"
                )

    @property
    def patches(self) -> dict:
        """The patches present, as ``{'actuator': PiezoPatch, 'sensor': PiezoPatch}``."""
        return {n: getattr(self, n) for n in _PATCH_NAMES if getattr(self, n) is not None}

    @classmethod
    def paper(cls) -> ArmParameters:
        """Table 1 of the paper plus the documented choices it leaves out.

        From Table 1 (Martinez and Nakano 2008): aluminium beam E = 76 GPa,
        L = 1 m, b = 50 mm, t_b = 4 mm, rho = 2840 kg/m^3; PZT patches
        E = 63 GPa, L_p = 0.2 m, w_p = 50 mm, t_p = 0.75 mm, rho = 7600 kg/m^3,
        d31 = -110 pm/V. Actuator on the top face, sensor on the bottom face,
        both at the root (x_p = 0), both poled along +y.

        Choices (not in the paper):

        * ``hub_inertia = 0.1`` kg m^2: the same order as the beam's own inertia
          about the hub (rho A L^3 / 3 = 0.189 kg m^2), typical of a laboratory
          DC motor with a hub clamp; it puts the first free-hub mode of the bare
          beam at 5.53 Hz (6.66 Hz with the patches).
        * ``permittivity = 1.5e-8`` F/m (about 1700 eps0): a PZT-5A-class
          ceramic, whose modulus (61-63 GPa) matches Table 1; C_p = 200 nF.
        * ``modal_damping = 0.005``: lightly damped aluminium structure
          (0.2-1 % is typical for bolted aluminium beams).
        * ``torque_limit = 5`` N m: about ten times the 0.44 N m peak rigid-body
          torque of the paper's 60-degree, 2-second maneuver.
        * ``voltage_limit = 200`` V: about 270 V/mm across the 0.75 mm patch,
          inside the usual drive-field limit of soft PZT.
        * ``tip_mass = 0``, ``tip_inertia = 0`` (the paper has no payload).
        """
        beam = Beam(length=1.0, width=0.05, thickness=4e-3, youngs_modulus=76e9,
                    density=2840.0)
        return cls(
            beam=beam, hub_inertia=0.1, tip_mass=0.0, tip_inertia=0.0,
            actuator=_paper_patch("top"), sensor=_paper_patch("bottom"),
            modal_damping=0.005, torque_limit=5.0, voltage_limit=200.0,
        )

    def replace(self, **changes) -> ArmParameters:
        """Return a copy with fields changed (same as :func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)
