"""Arm files and unit-slip checks: a file round trip equals the dataclass, a hand-written
file equals the dataclass built in code, and every unit slip is refused naming the field."""

import dataclasses
import json
import math
import warnings

import pytest

from smartbeam import ArmParameters, Beam, FileFormatError, ParameterWarning, PiezoPatch
from smartbeam.model import arm_template

tomllib = pytest.importorskip("tomllib")  # Python 3.11 (smartbeam falls back to tomli)

PAPER = ArmParameters.paper()

STEEL_TOML = """\
units = "SI"
hub_inertia = 0.02
tip_mass = 0.05
modal_damping = 0.004
torque_limit = 2.0
voltage_limit = 150.0

[beam]
length = 0.6
width = 0.03
thickness = 2e-3
youngs_modulus = 200e9
density = 7850

[actuator]
start = 0.1
length = 0.2
width = 0.03
thickness = 0.5e-3
youngs_modulus = 63e9
density = 7600.0
d31 = -110e-12
permittivity = 1.5e-8
face = "top"
polarity = 1

[sensor]
start = 0.1
length = 0.2
width = 0.03
thickness = 0.5e-3
youngs_modulus = 63e9
density = 7600.0
d31 = -110e-12
permittivity = 1.5e-8
face = "bottom"
polarity = -1
"""


def steel_params():
    """The arm of STEEL_TOML, built in code."""
    patch = PiezoPatch(start=0.1, length=0.2, width=0.03, thickness=0.5e-3,
                       youngs_modulus=63e9, density=7600.0, d31=-110e-12, permittivity=1.5e-8)
    return ArmParameters(
        beam=Beam(length=0.6, width=0.03, thickness=0.002, youngs_modulus=200e9,
                  density=7850.0),
        hub_inertia=0.02, tip_mass=0.05, tip_inertia=0.0, modal_damping=0.004,
        torque_limit=2.0, voltage_limit=150.0, actuator=patch,
        sensor=dataclasses.replace(patch, face="bottom", polarity=-1))


def variants():
    heavy = PAPER.replace(tip_mass=0.3, tip_inertia=2e-4, hub_inertia=0.15,
                          actuator=dataclasses.replace(PAPER.actuator, start=0.15),
                          sensor=dataclasses.replace(PAPER.sensor, start=0.15))
    return {"paper": PAPER, "steel": steel_params(), "heavy": heavy,
            "bare": PAPER.replace(actuator=None, sensor=None),
            "actuator only": PAPER.replace(sensor=None)}


def test_hand_written_file_is_the_dataclass(tmp_path):
    path = tmp_path / "steel.toml"
    path.write_text(STEEL_TOML)
    assert ArmParameters.from_file(path) == steel_params()


@pytest.mark.parametrize("suffix", [".toml", ".json"])
@pytest.mark.parametrize("name", list(variants()))
def test_round_trip_equals_the_dataclass(tmp_path, name, suffix):
    params = variants()[name]
    path = params.to_file(tmp_path / f"arm{suffix}")
    again = ArmParameters.from_file(path)
    assert again == params
    assert again.patches.keys() == params.patches.keys()


def test_json_file_has_the_nested_tables(tmp_path):
    path = steel_params().to_file(tmp_path / "arm.json")
    data = json.loads(path.read_text())
    assert data["format"] == {"name": "smartbeam-arm", "version": 1}
    assert data["units"] == "SI"
    assert set(data["beam"]) == {f.name for f in dataclasses.fields(Beam)}
    assert set(data["sensor"]) == {f.name for f in dataclasses.fields(PiezoPatch)}
    assert data["sensor"]["polarity"] == -1 and data["beam"]["thickness"] == 0.002


def test_template_is_the_paper_arm_with_a_comment_on_every_value():
    text = arm_template()
    assert ArmParameters.from_dict(tomllib.loads(text)) == PAPER
    lines = text.splitlines()
    values = [i for i, line in enumerate(lines) if " = " in line and not line.startswith("#")
              and not line.startswith(("format", "units"))]
    assert len(values) == 6 + 5 + 2 * 10  # top level, beam, two patches
    for i in values:
        j = i - 1
        while lines[j].startswith("#   "):  # wrapped comment lines
            j -= 1
        comment = lines[j]
        assert comment.startswith("# ") and ("MEASURE" in comment or "DATASHEET" in comment), \
            lines[i]
    for field in ("hub_inertia", "modal_damping", "permittivity", "polarity", "d31"):
        assert f"\n{field} = " in text


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: d["beam"].update(thicknes=d["beam"].pop("thickness")),
     r"unknown key '\[beam\] thicknes'.*did you mean 'thickness'"),
    (lambda d: d.pop("modal_damping"), r"lacks modal_damping"),
    (lambda d: d["actuator"].pop("permittivity"), r"\[actuator\] table lacks permittivity"),
    (lambda d: d["beam"].update(density="7850"), r"\[beam\] density must be a number"),
    (lambda d: d.update(hub_inertia=True), r"hub_inertia must be a number"),
    (lambda d: d["sensor"].update(polarity=2), r"\[sensor\] polarity must be 1 or -1"),
    (lambda d: d.update(payload=0.1), r"unknown key 'payload'"),
])
def test_bad_files_name_the_key(tmp_path, edit, match):
    data = steel_params().to_dict()
    edit(data)
    path = tmp_path / "arm.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=match) as info:
        ArmParameters.from_file(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("units", ["mm", "imperial", 1])
def test_units_other_than_si_are_refused(units):
    data = PAPER.to_dict()
    data["units"] = units
    with pytest.raises(FileFormatError, match="SI units"):
        ArmParameters.from_dict(data)


def test_unreadable_files(tmp_path):
    bad = tmp_path / "arm.toml"
    bad.write_text("[beam\nlength = 1")
    with pytest.raises(FileFormatError, match="not valid TOML"):
        ArmParameters.from_file(bad)
    with pytest.raises(FileFormatError, match="cannot read"):
        ArmParameters.from_file(tmp_path / "missing.toml")
    with pytest.raises(FileFormatError, match=r"\.toml or \.json"):
        ArmParameters.from_file(tmp_path / "arm.yaml")
    other = tmp_path / "gains.json"
    other.write_text(json.dumps({"format": {"name": "smartbeam-design", "version": 2}}))
    with pytest.raises(FileFormatError, match="not a 'smartbeam-arm' document"):
        ArmParameters.from_file(other)


# ----------------------------------------------------------------------- unit slips
def test_first_frequency_is_the_clamped_free_reference():
    # PHYSICS.md: the bare beam of Table 1, clamped-free, 3.3426 Hz
    assert PAPER.beam.first_frequency == pytest.approx(3.3426, abs=1e-4)


@pytest.mark.parametrize(("make", "field"), [
    (lambda: Beam(0.6, 30, 2, 200e9, 7850), "Beam.thickness"),            # mm for m
    (lambda: Beam(0.6, 0.03, 0.002, 200, 7850), "Beam: the first bending frequency"),  # GPa
    (lambda: Beam(0.6, 0.03, 0.002, 200e9, 7.85), "Beam.density"),        # g/cm^3
    (lambda: Beam(0.6, 0.03, 0.002, 200e9, 7.85e6), "Beam.density"),      # kg/m^3 x 1000
    (lambda: Beam(0.02, 0.03, 0.001, 2e12, 100.0), "Beam: the first bending frequency"),
    (lambda: dataclasses.replace(PAPER.actuator, thickness=0.75), "PiezoPatch.thickness"),
    (lambda: dataclasses.replace(PAPER.actuator, d31=-110.0), "PiezoPatch.d31"),
    (lambda: dataclasses.replace(PAPER.actuator, permittivity=1700.0),
     "PiezoPatch.permittivity"),
    (lambda: dataclasses.replace(PAPER.actuator, density=7.6), "PiezoPatch.density"),
])
def test_unit_slips_are_refused_naming_the_field(make, field):
    with pytest.raises(ValueError, match=field) as info:
        make()
    assert "SI" in str(info.value) or "units" in str(info.value)


def test_unit_slip_in_a_file_names_the_file_and_field(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(STEEL_TOML.replace("thickness = 2e-3", "thickness = 2"))
    with pytest.raises(ValueError, match=r"arm\.toml: Beam\.thickness = 2\.0 m is more than 5%"):
        ArmParameters.from_file(path)


@pytest.mark.parametrize(("changes", "field"), [
    ({"tip_mass": 50.0}, "ArmParameters.tip_mass"),
    ({"modal_damping": 0.5}, "ArmParameters.modal_damping"),
    ({"hub_inertia": 500.0}, "ArmParameters.hub_inertia"),
    ({"voltage_limit": 2000.0}, "ArmParameters.voltage_limit"),
    ({"tip_inertia": 1e-3}, "ArmParameters.tip_inertia"),
    ({"actuator": dataclasses.replace(PAPER.actuator, youngs_modulus=63.0)},
     "ArmParameters.actuator.youngs_modulus"),
    ({"beam": dataclasses.replace(PAPER.beam, youngs_modulus=76e13)}, "Beam.youngs_modulus"),
])
def test_unusual_values_warn_naming_the_field(changes, field):
    params = PAPER.replace(**changes)
    found = params.check(warn=False)
    assert len(found) == 1 and found[0].startswith(field)
    with pytest.warns(ParameterWarning, match=field):
        params.check()


def test_the_example_arms_are_not_unusual(tmp_path):
    for params in variants().values():
        assert params.check(warn=False) == []
    path = PAPER.replace(tip_mass=50.0).to_file(tmp_path / "heavy.toml")
    with pytest.warns(ParameterWarning, match="grams"):
        ArmParameters.from_file(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ArmParameters.from_file(path, check=False)
    assert math.isclose(ArmParameters.from_file(path, check=False).tip_mass, 50.0)
