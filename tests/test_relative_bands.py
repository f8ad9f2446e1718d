"""The settling bands relative to the maneuver's peak, and the paper's with/without ratio."""

import math

import numpy as np
import pytest

from smartbeam.cli import format_metrics
from smartbeam.loop.metrics import RELATIVE_BANDS, relative_settling_times, tip_settling_time
from smartbeam.report import run_paper_case
from smartbeam.report.paper import settling_ratio


def test_relative_band_definition():
    t = np.linspace(0.0, 4.0, 4001)
    envelope = np.where(t < 1.0, 1.0, np.exp(-2.0 * (t - 1.0)))
    tip = 2e-3 * envelope * np.cos(30.0 * t)
    m = relative_settling_times(t, tip, 1.0)
    peak = np.max(np.abs(tip[t < 1.0]))
    assert m["tip_peak_maneuver_mm"] == pytest.approx(1e3 * peak)
    for name, fraction in RELATIVE_BANDS.items():
        assert m[name] == tip_settling_time(t, tip, 1.0, fraction * peak)
        # the envelope reaches the band at ln(1 / fraction) / 2 after t_f
        assert m[name] <= math.log(1.0 / fraction) / 2.0 + 1e-3
    assert math.isnan(relative_settling_times(t, tip, 5.0)["tip_settling_time_2pct_s"])


def test_settling_ratio():
    assert settling_ratio(1.0, 0.5) == 2.0
    assert settling_ratio(math.inf, 0.5) == math.inf
    assert math.isnan(settling_ratio(math.inf, math.inf))
    assert settling_ratio(0.3, 0.0) == math.inf


def test_paper_metrics_print_the_ratio():
    res = run_paper_case(t_end=3.5, plant_modes=4, sample_rate=2000.0)
    m = res.metrics
    for key in RELATIVE_BANDS:
        w, wo = m[key]["with_pzt"], m[key]["without_pzt"]
        assert m["pzt_settling_ratio"][key] == settling_ratio(wo, w)
    text = format_metrics(m)
    assert "PZT settling-time ratio" in text and "0.5 % of peak" in text
