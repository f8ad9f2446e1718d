"""Validation of ArmParameters, Beam and PiezoPatch: bad input fails early and clearly."""

import dataclasses
import math

import pytest

from smartbeam import ArmParameters, Beam, PiezoPatch


@pytest.fixture
def paper():
    return ArmParameters.paper()


def test_paper_values_are_table_1(paper):
    beam = paper.beam
    assert (beam.youngs_modulus, beam.length, beam.width, beam.thickness, beam.density) == (
        76e9, 1.0, 0.05, 4e-3, 2840.0)
    for patch in (paper.actuator, paper.sensor):
        assert (patch.youngs_modulus, patch.length, patch.width, patch.thickness,
                patch.density, patch.d31, patch.start) == (
            63e9, 0.2, 0.05, 0.75e-3, 7600.0, -110e-12, 0.0)
    assert paper.actuator.face == "top" and paper.sensor.face == "bottom"


def test_derived_quantities_by_hand(paper):
    assert paper.beam.mass_per_length == pytest.approx(2840 * 0.05 * 0.004)
    assert paper.beam.bending_stiffness == pytest.approx(76e9 * 0.05 * 0.004**3 / 12)
    assert paper.actuator.e31 == pytest.approx(-110e-12 * 63e9)
    assert paper.actuator.capacitance == pytest.approx(1.5e-8 * 0.05 * 0.2 / 0.75e-3)


def test_frozen_and_replace(paper):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.hub_inertia = 1.0
    changed = dataclasses.replace(paper, tip_mass=0.2)
    assert changed.tip_mass == 0.2 and paper.tip_mass == 0.0
    assert paper.replace(hub_inertia=0.3).hub_inertia == 0.3
    bare = dataclasses.replace(paper, actuator=None, sensor=None)
    assert bare.patches == {}


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, -math.inf, "abc", None])
@pytest.mark.parametrize("field", ["length", "width", "thickness", "youngs_modulus", "density"])
def test_beam_rejects_nonsense(paper, field, bad):
    with pytest.raises(ValueError, match=f"Beam.{field}"):
        dataclasses.replace(paper.beam, **{field: bad})


@pytest.mark.parametrize("field", ["length", "width", "thickness", "youngs_modulus", "density",
                                   "permittivity"])
@pytest.mark.parametrize("bad", [0.0, -2.0, math.nan, math.inf])
def test_patch_rejects_nonsense(paper, field, bad):
    with pytest.raises(ValueError, match=f"PiezoPatch.{field}"):
        dataclasses.replace(paper.actuator, **{field: bad})


@pytest.mark.parametrize(("field", "bad"), [
    ("start", -0.1), ("start", math.nan), ("d31", 0.0), ("d31", math.inf),
    ("face", "side"), ("polarity", 0), ("polarity", 2), ("polarity", True),
])
def test_patch_rejects_bad_choices(paper, field, bad):
    with pytest.raises(ValueError, match=f"PiezoPatch.{field}"):
        dataclasses.replace(paper.actuator, **{field: bad})


@pytest.mark.parametrize(("field", "bad", "allowed"), [
    ("hub_inertia", 0.0, "> 0"), ("hub_inertia", math.nan, "> 0"),
    ("tip_mass", -0.01, ">= 0"), ("tip_mass", math.inf, ">= 0"),
    ("tip_inertia", -1e-4, ">= 0"), ("tip_inertia", math.nan, ">= 0"),
    ("tip_inertia", "heavy", "real number"),
    ("modal_damping", -0.1, ">= 0"), ("modal_damping", 1.5, "<= 0.999"),
    ("torque_limit", 0.0, "> 0"), ("voltage_limit", -5.0, "> 0"),
])
def test_arm_rejects_nonsense(paper, field, bad, allowed):
    with pytest.raises(ValueError, match=f"ArmParameters.{field}") as info:
        dataclasses.replace(paper, **{field: bad})
    assert allowed in str(info.value)


def test_tip_inertia_defaults_to_zero(paper):
    assert paper.tip_inertia == 0.0
    assert dataclasses.replace(paper, tip_inertia=1e-3).tip_inertia == 1e-3
    with pytest.raises(ValueError, match=r"ArmParameters\.tip_inertia must be >= 0, got -1"):
        dataclasses.replace(paper, tip_inertia=-1)


def test_patch_past_the_tip_is_refused(paper):
    long_patch = dataclasses.replace(paper.actuator, start=0.9, length=0.2)
    with pytest.raises(ValueError, match=r"actuator runs past the tip.*1\.1"):
        dataclasses.replace(paper, actuator=long_patch)


def test_patch_wider_than_beam_is_refused(paper):
    wide = dataclasses.replace(paper.sensor, width=0.06)
    with pytest.raises(ValueError, match=r"sensor.width"):
        dataclasses.replace(paper, sensor=wide)


def test_overlapping_patches_on_one_face_are_refused(paper):
    same_face = dataclasses.replace(paper.sensor, face="top", start=0.1)
    with pytest.raises(ValueError, match="overlap on the top face"):
        dataclasses.replace(paper, sensor=same_face)
    # touching but not overlapping is fine, and so are opposite faces
    dataclasses.replace(paper, sensor=dataclasses.replace(paper.sensor, face="top", start=0.2))


def test_wrong_types_are_refused(paper):
    with pytest.raises(ValueError, match=r"ArmParameters.beam"):
        ArmParameters(beam="steel", hub_inertia=0.1)
    with pytest.raises(ValueError, match=r"ArmParameters.actuator"):
        dataclasses.replace(paper, actuator=paper.beam)
    with pytest.raises(ValueError, match=r"Beam\.thickness must be < Beam\.width"):
        Beam(length=1, width=0.01, thickness=0.02, youngs_modulus=1e9, density=1e3)
    assert isinstance(paper.actuator, PiezoPatch)
