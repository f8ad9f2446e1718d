"""A real measurement: the free decay of a clamped aluminium cantilever with four PZT
patches (tests/data/takacs_cantilever, from a public repository; source and licence in
its README.md), modelled from its published geometry."""

import warnings
from pathlib import Path

import numpy as np
import pytest

from smartbeam import ArmParameters, FlexibleArm, calibrate
from smartbeam.model.calibration import (
    CalibrationWarning,
    FreeDecayData,
    UnidentifiableError,
    identify_modes,
    read_measurement,
)

DATA = Path(__file__).parent / "data" / "takacs_cantilever"
#: From here on the tip stays below 1.5 mm: the linear (small-amplitude) part of the decay
LINEAR_FROM = 10.0


@pytest.fixture(scope="module")
def published():
    return ArmParameters.from_file(DATA / "arm.toml")


@pytest.fixture(scope="module")
def record():
    return read_measurement(DATA / "free_decay.csv", "free-decay", hub="locked", n_modes=1)


@pytest.fixture(scope="module")
def linear_part(record):
    keep = record.time >= LINEAR_FROM
    return FreeDecayData(record.time[keep], record.signal[keep], hub="locked", n_modes=1,
                         source="free_decay.csv after 10 s")


def _spectral_peak(data):
    """The first mode's frequency as the peak of the zero-padded spectrum: an estimator
    independent of identify_modes (resolution 0.6 mHz)."""
    n = 2**18
    y = data.signal - data.signal.mean()
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size), n))
    return np.fft.rfftfreq(n, 1 / data.sample_rate)[np.argmax(spectrum)]


def test_the_record_is_what_the_readme_says(record, linear_part):
    assert record.sample_rate == pytest.approx(100.0)
    assert record.time.size == 3500
    est = identify_modes(record)
    assert est.start > 0  # the three clipped samples at the 15 mm limit are left out
    assert np.abs(record.signal).max() == pytest.approx(15.0, abs=1e-3)
    small = identify_modes(linear_part)
    assert small.frequencies[0] == pytest.approx(8.242, abs=2e-3)
    # (the frequency still drifts by 0.2 % over the window, which the two weigh differently)
    assert small.frequencies[0] == pytest.approx(_spectral_peak(linear_part), rel=2e-3)
    assert 0.002 < small.damping[0] < 0.005
    # the clamp softens: the full record, dominated by large amplitudes, rings lower
    assert est.frequencies[0] < small.frequencies[0]


def test_the_published_geometry_predicts_the_first_frequency(published, linear_part):
    measured = identify_modes(linear_part).frequencies[0]
    model = FlexibleArm(published, 6).clamped_frequencies()[0]
    assert abs(model / measured - 1) < 0.015  # measured: +1.1 %


def test_a_fit_to_the_free_decay_matches_it(published, linear_part):
    measured = identify_modes(linear_part)
    result = calibrate(published, linear_part, free=["youngs_modulus", "modal_damping"])
    arm = FlexibleArm(result.params, result.n_modes)
    assert abs(arm.clamped_frequencies()[0] / measured.frequencies[0] - 1) < 0.005
    assert result.values["modal_damping"] == pytest.approx(measured.damping[0], rel=1e-3)
    assert 60e9 < result.values["youngs_modulus"] < 70e9  # an aluminium, not a fluke


def test_one_mode_cannot_separate_modulus_and_clamp(published, linear_part):
    with pytest.raises(UnidentifiableError, match="youngs_modulus") as err:
        calibrate(published, linear_part, free=["youngs_modulus", "root_stiffness"])
    assert any("root_stiffness" in c for c in err.value.combinations)


@pytest.mark.slow
def test_an_estimate_without_a_model_mode_is_left_out(published, record):
    """Asked for two modes, the identification splits the amplitude-dependent first mode
    of the whole record in two; the second estimate has no model mode near it and is
    dropped (not matched to the 51 Hz second mode)."""
    data = FreeDecayData(record.time, record.signal, hub="locked", n_modes=2)
    with pytest.warns(CalibrationWarning, match="is left out"):
        result = calibrate(published, data, free=["youngs_modulus"])
    assert list(result.measurements[0].modes) == [1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        model = FlexibleArm(result.params, result.n_modes).clamped_frequencies()[0]
    assert model == pytest.approx(result.measurements[0].frequencies[0], rel=1e-6)


#: The README's first mode of the small-amplitude part (one mode from 10 s on at 8.242
#: Hz); the second (about 51 Hz) lies above the record's 50 Hz Nyquist frequency: the
#: record holds one mode.
DOCUMENTED_FIRST = 8.242


@pytest.mark.parametrize("start", [pytest.param(0.0, marks=pytest.mark.slow), LINEAR_FROM])
def test_the_automatic_count_finds_the_one_mode_below_nyquist(record, start):
    """Without n_modes the identification counts the modes itself: the whole record (whose
    frequency drifts with the amplitude) and its small-amplitude part each hold one mode,
    near the documented first frequency -- not the drifting mode split in two, nor the
    weak component near 36 Hz of the small-amplitude part."""
    keep = record.time >= start
    data = FreeDecayData(record.time[keep], record.signal[keep], hub="locked")
    est = identify_modes(data)
    assert est.frequencies.size == 1, est.frequencies
    assert est.frequencies[0] == pytest.approx(DOCUMENTED_FIRST, rel=0.005)


def test_the_command_line_fit_of_the_record(tmp_path, capsys, linear_part):
    from smartbeam.cli import main

    base = ["fit", "--arm", str(DATA / "arm.toml"), "--data", str(DATA / "free_decay.csv"),
            "--hub", "locked", "--free", "youngs_modulus,modal_damping"]
    out = tmp_path / "calibrated.toml"
    assert main([*base, "--kind", "free-decay", "--decay-start", "10", "--decay-modes", "1",
                 "--out", str(out)]) == 0
    told = [line for line in capsys.readouterr().out.splitlines() if "identified" in line]
    assert len(told) == 1 and "identified modes: 8.2421 Hz" in told[0]
    # the same without --decay-modes: the automatic count finds the one mode
    auto = tmp_path / "auto.toml"
    assert main([*base, "--kind", "free-decay", "--decay-start", "10", "--out", str(auto)]) == 0
    found = [line for line in capsys.readouterr().out.splitlines() if "identified" in line]
    assert found == told
    assert ArmParameters.from_file(auto) == ArmParameters.from_file(out)
    fitted = FlexibleArm(ArmParameters.from_file(out), 6).clamped_frequencies()[0]
    assert fitted == pytest.approx(identify_modes(linear_part).frequencies[0], rel=5e-3)
    for extra, message in ((["--kind", "frf", "--decay-start", "10"],
                            "--decay-start applies to --kind free-decay only"),
                           (["--kind", "free-decay", "--decay-modes", "9"],
                            "--decay-modes must be 1 to 8"),
                           (["--kind", "free-decay", "--decay-start", "40"],
                            "leave at least 32 samples")):
        assert main([*base, *extra, "--out", str(tmp_path / "x.toml")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
