"""Where the PZT pays off: the study's settling times are those of single simulations of
the same loops, read by a direct numpy scan (not the metric code)."""

import numpy as np
import pytest

import smartbeam
from smartbeam import ArmParameters, FlexibleArm, QuinticTrajectory, build_loop, split
from smartbeam.studies import PZTPayoff, plot_pzt_payoff, pzt_payoff

P = ArmParameters.paper()


@pytest.fixture(scope="module")
def design():
    return smartbeam.default_design(split(FlexibleArm(P, 3)))


def _settle(resp, t_f, fraction):
    t, tip = resp.time, np.asarray(resp.outputs["tip"])
    peak = np.max(np.abs(tip[t < t_f]))
    idx = np.nonzero(t >= t_f)[0]
    done = next((i for i in idx if np.all(np.abs(tip[i:]) < fraction * peak)), None)
    return np.inf if done is None else t[done] - t_f


def test_study_matches_single_runs(design):
    res = pzt_payoff(design, P, hub_inertia=(0.1, 0.3), maneuver_time=(1.0, 2.0),
                     tip_mass=(0.05,), plant_modes=4, sample_rate=2000.0, settle_time=2.0)
    assert res.ratio_map.shape == (2, 2) and res.ratio_payload.shape == (1,)
    for i, hub in enumerate((0.1, 0.3)):
        for j, t_f in enumerate((1.0, 2.0)):
            traj = QuinticTrajectory.from_degrees(0.0, 60.0, t_f)
            times = []
            for pzt in (True, False):
                loop = build_loop(design, P, plant_modes=4, sample_rate=2000.0, pzt=pzt,
                                  plant_params=P.replace(hub_inertia=hub), certify="off")
                times.append(_settle(loop.simulate(traj, t_f + 2.0), t_f, 0.005))
            assert res.with_pzt["map"][i, j] == pytest.approx(times[0], abs=1e-9)
            assert res.without_pzt["map"][i, j] == pytest.approx(times[1], abs=1e-9)
            if np.isfinite(times).all() and times[0] > 0:
                assert res.ratio_map[i, j] == pytest.approx(times[1] / times[0], rel=1e-9)
    fig = plot_pzt_payoff(res, label="default design")
    assert len(fig.axes) == 3  # two panels and a colour bar
    assert isinstance(res.to_dict(), dict)


def test_bad_arguments(design):
    with pytest.raises(ValueError, match="metric"):
        pzt_payoff(design, metric="tip_settling_time_s")
    with pytest.raises(ValueError, match="hub_inertia"):
        pzt_payoff(design, hub_inertia=())
    with pytest.raises(ValueError, match="PZTPayoff"):
        plot_pzt_payoff("x")
    assert PZTPayoff.__doc__
