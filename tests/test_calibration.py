"""Calibration against the tests' finite-element reference (tests/references.py), not
against smartbeam's own model: synthetic measurements of a "true" arm (moduli, payload and
damping off the datasheet's) with noise, fitted from the datasheet arm, must recover the
true values inside their confidence intervals."""

import dataclasses
import json
import warnings

import numpy as np
import pytest
import references as ref

from smartbeam import ArmParameters, FlexibleArm, calibrate
from smartbeam.cli import main
from smartbeam.model.calibration import (
    CalibrationWarning,
    FreeDecayData,
    FrequencyData,
    FrequencyResponseData,
    MeasurementError,
    UnidentifiableError,
    identify_modes,
    model_response,
    read_measurement,
)

PAPER = ArmParameters.paper()
ZETA = (0.004, 0.007, 0.012)
TRUE = PAPER.replace(beam=dataclasses.replace(PAPER.beam, youngs_modulus=72e9),
                     tip_mass=0.03, modal_damping=ZETA)
SPEC = ref.spec_from_parameters(TRUE)


def _inside(result, name, value):
    lo, hi = result.intervals[name]
    return lo <= value <= hi


@pytest.fixture(scope="module")
def decay_record():
    """A free decay of the clamped FE arm: 1 % noise, a DC offset, a saturated start."""
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 5.0, 1 / 400)
    clean = ref.fe_free_decay(SPEC, t, ZETA, [1.0, 0.5], hub="clamped", n_elem=60)
    y = np.clip(clean + 0.2 + 0.01 * rng.standard_normal(t.size), -1.4, 1.4)
    return t, y


def test_frequencies_recover_the_true_arm():
    rng = np.random.default_rng(3)
    f = ref.fe_frequencies(SPEC, 3, "clamped", n_elem=100)
    sigma = 1e-3 * f
    measured = f + sigma * rng.standard_normal(3)
    result = calibrate(PAPER, FrequencyData(measured, hub="locked", sigma=sigma),
                       free=["youngs_modulus", "tip_mass"], absolute_sigma=True)
    assert _inside(result, "youngs_modulus", 72e9)
    assert _inside(result, "tip_mass", 0.03)
    assert result.values["youngs_modulus"] == pytest.approx(72e9, rel=0.01)
    assert result.rms_after < 3.0 < 30 < result.rms_before  # noise-level after the fit
    assert result.params.beam.youngs_modulus == result.values["youngs_modulus"]


def test_free_hub_frequencies():
    f = ref.fe_frequencies(SPEC, 3, "free", n_elem=100)
    result = calibrate(PAPER, FrequencyData(f, hub="free"), free=["youngs_modulus",
                                                                  "tip_mass"])
    assert result.values["youngs_modulus"] == pytest.approx(72e9, rel=1e-3)
    assert result.values["tip_mass"] == pytest.approx(0.03, rel=1e-2)


def test_free_decay_identification(decay_record):
    t, y = decay_record
    est = identify_modes(FreeDecayData(t, y, hub="locked"))
    f = ref.fe_frequencies(SPEC, 2, "clamped", n_elem=60)
    assert est.start > 0.1  # the clipped start is left out
    np.testing.assert_allclose(est.frequencies, f, rtol=1e-3)
    assert np.all(np.abs(est.frequencies - f) < 5 * est.frequency_std + 1e-5 * f)
    np.testing.assert_allclose(est.damping, ZETA[:2], rtol=0.1)
    assert est.offset == pytest.approx(0.2, abs=0.01)
    assert est.rms_residual == pytest.approx(0.01, rel=0.2)  # the noise


def test_free_decay_calibration(decay_record):
    t, y = decay_record
    result = calibrate(PAPER, FreeDecayData(t, y, hub="locked"),
                       free=["youngs_modulus", "tip_mass", "modal_damping_1",
                             "modal_damping_2"])
    for name, value in (("youngs_modulus", 72e9), ("tip_mass", 0.03),
                        ("modal_damping_1", ZETA[0]), ("modal_damping_2", ZETA[1])):
        assert _inside(result, name, value), (name, result.intervals[name])
    assert result.params.modal_damping[:2] == pytest.approx(ZETA[:2], rel=0.1)
    box = result.uncertainty
    assert set(box) == {"youngs_modulus", "tip_mass", "damping_scale"}
    assert box["youngs_modulus"][0] < 72e9 < box["youngs_modulus"][1]


def _frf(inp, out, n=60, noise=0.01, seed=5):
    rng = np.random.default_rng(seed)
    f = np.geomspace(2.0, 40.0, n)
    h = ref.fe_damped_response(SPEC, 2 * np.pi * f, ZETA, hub="free", n_elem=60)[(out, inp)]
    h = h * (1 + noise * (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / np.sqrt(2))
    return FrequencyResponseData(f, h, inp, out, hub="free", sigma=noise)


@pytest.mark.parametrize("inp, out", [("v_pa", "v_ps"), ("tau", "tip")])
def test_frf_fit_collocated_and_not(inp, out):
    """v_pa -> v_ps is collocated (interlaced poles and zeros), tau -> tip is not."""
    start = PAPER.replace(modal_damping=ZETA)
    result = calibrate(start, _frf(inp, out), free=["youngs_modulus", "tip_mass",
                                                    "modal_damping_1"])
    assert _inside(result, "youngs_modulus", 72e9)
    assert _inside(result, "tip_mass", 0.03)
    assert _inside(result, "modal_damping_1", ZETA[0])
    assert result.condition_number < 1e3


def test_model_response_matches_the_reference_on_the_locked_hub():
    arm = FlexibleArm(TRUE, 8)
    f = np.array([1.0, 10.0, 30.0])
    expected = ref.fe_damped_response(SPEC, 2 * np.pi * f, ZETA, hub="clamped",
                                      n_elem=60)[("tip", "v_pa")]
    h = model_response(arm, FrequencyResponseData(f, expected, "v_pa", "tip", hub="locked"))
    np.testing.assert_allclose(h, expected, rtol=1e-3)


def test_locked_static_gains_are_the_analytic_ones():
    arm = FlexibleArm(TRUE, 3)
    v_ps, tip = arm.locked_static_gains("exact")
    assert tip == pytest.approx(ref.static_tip_per_volt(SPEC), rel=1e-9)
    assert v_ps == pytest.approx(ref.static_sensor_per_volt(SPEC), rel=1e-9)


def test_unidentifiable_combination_is_named():
    bare = PAPER.replace(actuator=None, sensor=None)
    spec = ref.spec_from_parameters(bare)
    f = ref.fe_frequencies(spec, 3, "clamped", n_elem=60)
    # a uniform clamped beam: the frequencies depend on E / rho only
    with pytest.raises(UnidentifiableError, match="youngs_modulus and density only together"):
        calibrate(bare, FrequencyData(f, hub="locked"), free=["youngs_modulus", "density"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = calibrate(bare, FrequencyData(f, hub="locked"),
                           free=["youngs_modulus", "density"], on_unidentifiable="warn")
    assert any(issubclass(w.category, CalibrationWarning) for w in caught)
    assert not np.isfinite(result.std["density"])
    # frequencies do not depend on the patches' coupling at all
    with pytest.raises(UnidentifiableError, match="coupling_scale .the measurements do not"):
        calibrate(PAPER, FrequencyData(f[:2], hub="locked"),
                  free=["youngs_modulus", "coupling_scale"])


@pytest.mark.parametrize("free, match", [
    (["stiffness"], "unknown parameter 'stiffness'"),
    (["modal_damping", "modal_damping_2"], "mixes damping forms"),
    ([], "at least one"),
])
def test_bad_free_names(free, match):
    with pytest.raises(ValueError, match=match):
        calibrate(PAPER, FrequencyData([4.0]), free=free)


# ------------------------------------------------------------------------ files
@pytest.mark.parametrize("text, match", [
    ("time [ms],v\n" + "".join(f"{i},{i % 3}\n" for i in range(40)), "in 'ms'"),
    ("frequency [rad/s]\n25.0\n", "rad/s"),
    ("mode,freq_khz\n1,x\n", "not a number"),
    ("1.0,2.0\n3.0,4.0\n", "header"),
    ("mode,damping\n1,0.01\n", "no frequency column"),
    ("frequency [Hz],magnitude,phase\n1,2,3\n", "phase column needs its unit"),
])
def test_bad_measurement_files(tmp_path, text, match):
    path = tmp_path / "m.csv"
    path.write_text(text)
    kind = "free-decay" if text.startswith("time") else (
        "frf" if "magnitude" in text else "frequencies")
    with pytest.raises(MeasurementError, match=match):
        read_measurement(path, kind)


def test_sample_rate_too_low_for_the_modes():
    t = np.arange(0, 2, 0.01)
    with pytest.raises(MeasurementError, match="sample rate 100 Hz is too low"):
        FreeDecayData(t, np.cos(2 * np.pi * 3 * t), max_frequency=60.0)


def test_frf_file_in_magnitude_and_phase(tmp_path):
    data = _frf("v_pa", "v_ps", n=5, noise=1e-9)
    rows = "".join(f"{f},{20 * np.log10(abs(h))},{np.degrees(np.angle(h))}\n"
                   for f, h in zip(data.frequency, data.response, strict=True))
    path = tmp_path / "frf.csv"
    path.write_text("frequency [Hz],magnitude [dB],phase [deg]\n" + rows)
    read = read_measurement(path, "frf", hub="free")
    np.testing.assert_allclose(read.response, data.response, rtol=1e-9)


def test_cli_fit_writes_the_calibrated_arm(tmp_path, capsys):
    f = ref.fe_frequencies(SPEC, 3, "clamped", n_elem=60)
    data = tmp_path / "tap.csv"
    data.write_text("mode,frequency [Hz]\n" + "".join(f"{i + 1},{float(x)!r}\n"
                                                      for i, x in enumerate(f)))
    arm = PAPER.to_file(tmp_path / "arm.toml")
    out = tmp_path / "calibrated.toml"
    code = main(["fit", "--arm", str(arm), "--data", str(data), "--kind", "frequencies",
                 "--hub", "locked", "--free", "youngs_modulus,tip_mass", "--out", str(out)])
    assert code == 0
    fitted = ArmParameters.from_file(out)
    assert fitted.beam.youngs_modulus == pytest.approx(72e9, rel=1e-3)
    report = json.loads((tmp_path / "calibrated.calibration.json").read_text())
    assert report["format"]["name"] == "smartbeam-calibration"
    assert set(report["uncertainty"]) == {"youngs_modulus", "tip_mass"}
    code = main(["fit", "--data", str(data), "--kind", "free-decay", "--hub", "locked",
                 "--free", "youngs_modulus", "--out", str(tmp_path / "x.toml")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "first column must be the time" in err[0]


def test_plot_calibration_panels(decay_record):
    from matplotlib.figure import Figure

    from smartbeam.model.plotting import plot_calibration

    t, y = decay_record
    result = calibrate(PAPER, [FreeDecayData(t, y, hub="locked"), _frf("v_pa", "v_ps", n=20)],
                       free=["youngs_modulus", "tip_mass", "modal_damping_1"])
    fig = plot_calibration(result)
    assert isinstance(fig, Figure) and len(fig.axes) == 3  # the decay; magnitude and phase
    before, after = result.predictions(result.initial), result.predictions()
    # the figure's numbers: the fit moved the model's frequencies onto the measured ones
    err = [np.abs(p["model"] / p["measured"] - 1).max() for p in (before[0], after[0])]
    assert err[1] < err[0] / 10


def test_frf_fit_on_a_further_patch_channel():
    """The mid-span actuator of a four-patch arm to its near-tip sensor (FE reference with
    every patch; the channel's patches as the reference's pair)."""
    from test_patch_array import ARRAY

    true = ARRAY.replace(beam=dataclasses.replace(ARRAY.beam, youngs_modulus=72e9),
                         modal_damping=0.0)
    spec = ref.spec_from_parameters(true)
    patches = dict(zip(true.patches, spec.patches, strict=True))
    f = np.geomspace(2.0, 40.0, 30)
    channel = ref.with_channel(spec, patches["patch1"], patches["patch2"])
    h = ref.fe_frequency_response(channel, 2 * np.pi * f, n_elem=80)[("v_ps", "v_pa")]
    data = FrequencyResponseData(f, h + 0j, "v_pa_patch1", "v_ps_patch2", hub="free")
    result = calibrate(ARRAY.replace(modal_damping=0.0), data, free=["youngs_modulus"])
    assert result.values["youngs_modulus"] == pytest.approx(72e9, rel=1e-3)


def test_two_estimates_on_one_model_mode_keep_the_stronger():
    """A decay with two close components (4.10 and 4.16 Hz, amplitudes 1 and 0.4) where
    the paper's clamped beam has one mode (4.12 Hz; the next at 23.7 Hz): the weaker
    estimate is left out with a warning instead of being matched to mode 2."""
    from smartbeam.model.calibration import CalibrationWarning

    t = np.arange(0.0, 20.0, 0.025)
    y = (np.exp(-0.1 * t) * np.cos(2 * np.pi * 4.10 * t)
         + 0.4 * np.exp(-0.1 * t) * np.cos(2 * np.pi * 4.16 * t + 1.0))
    y = y + 1e-3 * np.random.default_rng(0).standard_normal(t.size)
    data = FreeDecayData(t, y, hub="locked", n_modes=2)
    assert identify_modes(data).frequencies.size == 2
    with pytest.warns(CalibrationWarning, match="4.16 Hz is left out"):
        result = calibrate(ArmParameters.paper(), data, free=["youngs_modulus"])
    fitted = result.measurements[0]
    assert list(fitted.modes) == [1]
    assert fitted.frequencies[0] == pytest.approx(4.10, abs=2e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        model = FlexibleArm(result.params, result.n_modes).clamped_frequencies()[0]
    assert model == pytest.approx(fitted.frequencies[0], rel=1e-6)


def test_the_automatic_count_leaves_out_a_component_far_from_every_model_mode():
    """A decay of the paper's clamped beam (first mode 2 % above the model's) with a
    component at 17 Hz, far from the model's modes (4.12 and 23.7 Hz: a factor 1.39
    from the nearest): counted automatically it is left out with a warning, not matched
    to mode 2, and the fit puts the model's first mode on the record's; asked for two
    modes, the fit takes it as mode 2 (the user's count)."""
    from smartbeam.model.calibration import MODEL_MATCH_FACTOR, CalibrationWarning

    paper = ArmParameters.paper()
    f1 = 1.02 * FlexibleArm(paper, 6).clamped_frequencies()[0]
    t = np.arange(0.0, 10.0, 0.01)
    y = (np.exp(-0.1 * t) * np.cos(2 * np.pi * f1 * t)
         + 0.3 * np.exp(-0.3 * t) * np.cos(2 * np.pi * 17.0 * t + 1.0))
    y = y + 1e-3 * np.random.default_rng(1).standard_normal(t.size)
    assert 23.7 / 17.0 > MODEL_MATCH_FACTOR
    with pytest.warns(CalibrationWarning, match=r"17 Hz is left out: no mode of the model"):
        result = calibrate(paper, FreeDecayData(t, y, hub="locked"), free=["youngs_modulus"])
    assert list(result.measurements[0].modes) == [1]
    fitted = FlexibleArm(result.params, result.n_modes).clamped_frequencies()[0]
    assert fitted == pytest.approx(f1, rel=1e-4)
    told = calibrate(paper, FreeDecayData(t, y, hub="locked", n_modes=2),
                     free=["youngs_modulus"], on_unidentifiable="warn")
    assert list(told.measurements[0].modes) == [1, 2]
