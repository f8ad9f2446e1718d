"""Singular-perturbation split: the checks the physics demands (issue 3)."""

import dataclasses
import math
import types
import warnings

import control
import numpy as np
import pytest

from smartbeam import (
    ArmParameters,
    FlexibleArm,
    SeparationWarning,
    SplitError,
    split,
)


@pytest.fixture(scope="module")
def paper():
    return ArmParameters.paper()


@pytest.fixture(scope="module")
def model(paper):
    return split(FlexibleArm(paper, 4))


def _stiffer(params, factor):
    return dataclasses.replace(
        params,
        beam=dataclasses.replace(params.beam, youngs_modulus=params.beam.youngs_modulus * factor),
        actuator=dataclasses.replace(params.actuator,
                                     youngs_modulus=params.actuator.youngs_modulus * factor),
        sensor=dataclasses.replace(params.sensor,
                                   youngs_modulus=params.sensor.youngs_modulus * factor),
    )


def test_slow_inertia_is_schur_complement(model):
    """(H_tt - H_tq H_qq^-1 H_qt)^-1 computed from H = M^-1 equals M_tt."""
    h = np.linalg.inv(model.arm.M)
    schur = h[0, 0] - h[0, 1:] @ np.linalg.solve(h[1:, 1:], h[1:, 0])
    assert 1.0 / schur == pytest.approx(model.arm.M[0, 0], rel=1e-10)
    assert model.slow_inertia == pytest.approx(model.arm.M[0, 0], rel=1e-14)
    b = model.slow.B[1, 0]
    assert b == pytest.approx(1.0 / model.arm.M[0, 0], rel=1e-14)


def test_slow_model_signals(model):
    assert model.slow.state_labels == ["theta", "theta_dot"]
    assert model.slow.input_labels == ["tau"]
    assert model.slow.output_labels == ["theta", "theta_dot"]
    assert np.allclose(model.slow.poles(), 0.0)


def test_fast_model_signals(model):
    n = model.n_modes
    assert model.fast.state_labels == [f"z_f{j}" for j in range(1, n + 1)] + [
        f"eps_dz_f{j}" for j in range(1, n + 1)]
    assert model.fast.input_labels == ["v_pa", "tau_f"]
    assert model.fast.output_labels == ["v_ps"]


def test_fast_frequencies_are_free_hub_frequencies(model):
    wn = np.sort(np.abs(model.fast.poles()))[::2]
    assert wn / (2 * np.pi) == pytest.approx(model.arm.natural_frequencies(), rel=1e-9)


def test_epsilon_is_inverse_first_clamped_frequency(model):
    omega_c1 = 2 * np.pi * model.arm.clamped_frequencies()[0]
    assert model.epsilon == pytest.approx(1 / omega_c1, rel=1e-9)
    assert model.k_m == pytest.approx(omega_c1**2, rel=1e-9)


def test_fast_eigenvalues_do_not_depend_on_normalisation(paper):
    a = split(FlexibleArm(paper, 4, normalization="mass"))
    b = split(FlexibleArm(paper, 4, normalization="tip"))
    assert not math.isclose(a.epsilon, b.epsilon, rel_tol=1e-3)  # eps itself does depend
    pa, pb = (np.sort_complex(m.fast.poles()) for m in (a, b))
    assert np.allclose(pa, pb, rtol=1e-8, atol=0)
    # the fast time scale multiplies eigenvalues by eps
    assert np.allclose(np.sort_complex(a.fast_model("fast").poles()), a.epsilon * pa)


def test_fast_subsystem_reproduces_full_flexible_response(model):
    """For a linear arm the q-dynamics of the fast model are exact (hub eliminated)."""
    full = model.arm.linear_system()
    fast = model.fast_model(outputs=["v_ps", "tip"])
    omega = np.geomspace(1.0, 2000.0, 50)
    g_full = full.frequency_response(omega).complex  # (out, in, w)
    g_fast = fast.frequency_response(omega).complex
    assert np.allclose(g_fast[0, 0], g_full[1, 1], rtol=1e-8)      # v_pa -> v_ps
    assert np.allclose(g_fast[1, 1], g_full[2, 0], rtol=1e-8)      # tau(_f) -> tip


def test_quasi_steady_deflection_is_static_inertial_load(model):
    """K q_s = -M_qt * (tau / M_tt): the beam carrying its own rigid-body inertia load."""
    tau = 0.7
    q_s = model.quasi_steady(tau)["q_s"]
    load = -model.arm.M[1:, 0] * tau / model.arm.M[0, 0]
    assert np.allclose(model.arm.K_qq @ q_s, load, rtol=1e-10)
    # tip and sensor: the retained modes plus the static response of the modes left out,
    # which together are the exact static deflection under that load
    arm = model.arm
    quasi = model.quasi_steady(tau)
    assert quasi["tip"] == pytest.approx(arm.tip_vector @ q_s + arm.feedthrough("tip", "tau") * tau)
    assert quasi["tip"] == pytest.approx(arm.static_gains("exact")[2, 0] * tau, rel=1e-12)
    assert quasi["v_ps"] == pytest.approx(arm.static_gains("exact")[1, 0] * tau, rel=1e-12)
    plain = split(FlexibleArm(arm.params, arm.n_modes, "none")).quasi_steady(tau)
    assert plain["tip"] == pytest.approx(arm.tip_vector @ q_s)


@pytest.mark.parametrize("scale", [100.0, 1e4])
def test_composite_error_falls_with_epsilon(paper, scale):
    bandwidth = 3.0
    nominal = split(FlexibleArm(paper, 3))
    stiff = split(FlexibleArm(_stiffer(paper, scale), 3))
    eps_ratio = stiff.epsilon / nominal.epsilon
    assert eps_ratio == pytest.approx(scale**-0.5, rel=1e-6)
    r0 = nominal.separation_report(bandwidth)
    r1 = stiff.separation_report(bandwidth)
    for key in ("maneuver theta", "maneuver tip", "step theta"):
        assert r1.time_errors[key] <= 1.5 * eps_ratio * r0.time_errors[key], key
    for key in r0.frequency_errors:
        assert r1.frequency_errors[key] <= 1.5 * eps_ratio * r0.frequency_errors[key], key


def test_composite_matches_full_model_for_step(model):
    """Independent check with python-control's simulation of the full model."""
    t = np.linspace(0, 1.0, 2001)
    tau = np.full_like(t, 0.2)
    full = model.arm.linear_system()
    ref = control.forced_response(full, t, np.vstack([tau, 0 * tau])).outputs
    comp = model.composite_response(t, tau)
    assert np.max(np.abs(ref[2] - comp["tip"])) < 1e-8 * np.max(np.abs(ref[2]))
    assert np.max(np.abs(ref[0] - comp["theta"])) < 5e-3 * np.max(np.abs(ref[0]))


def test_separation_report(model):
    report = model.separation_report(3.0)
    assert report.verdict == "holds"
    assert report.ratio == pytest.approx(3.0 / (2 * np.pi * model.arm.natural_frequencies()[0]))
    assert report.fast_damping == pytest.approx(model.arm.params.modal_damping, rel=1e-6)
    text = str(report)
    assert "verdict: the split holds" in text and "epsilon" in text
    assert report.to_dict()["verdict"] == "holds"


def test_marginal_bandwidth_warns(model):
    with pytest.warns(SeparationWarning, match="marginal|fails"):
        model.check_bandwidth(0.3 * model.slowest_fast_frequency)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model.check_bandwidth(3.0)


def test_bandwidth_at_fast_mode_is_refused(model):
    with pytest.raises(SplitError, match="at or above the slowest fast frequency"):
        model.separation_report(model.slowest_fast_frequency)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="bandwidth"):
            model.separation_report(bad)


def _fake_arm(arm, **changes):
    fields = {k: getattr(arm, k) for k in ("M", "K", "D", "B_pa", "C_ps", "tip_vector",
                                            "n_modes", "has_actuator", "has_sensor")}
    fields.update(changes)
    return types.SimpleNamespace(**fields)


def test_unstable_fast_part_is_refused(model):
    arm = model.arm
    with pytest.raises(SplitError, match="fast subsystem is unstable"):
        split(_fake_arm(arm, D=-arm.D))
    k = arm.K.copy()
    k[1, 1] = -k[1, 1]
    with pytest.raises(SplitError, match="K_qq is not positive definite"):
        split(_fake_arm(arm, K=k))


def test_bad_fast_model_arguments(model):
    with pytest.raises(ValueError, match="time_scale"):
        model.fast_model("slow")
    with pytest.raises(ValueError, match="output must be"):
        model.fast_model(outputs=["theta"])


def test_composite_includes_the_feedthrough(model):
    """composite(): tip and v_ps = retained modes + D_residual [tau_s + tau_f, v_pa]."""
    arm = model.arm
    nt = 5
    rng = np.random.default_rng(3)
    tau_s, tau_f, v_pa = rng.standard_normal((3, nt))
    fast_state = rng.standard_normal((2 * model.n_modes, nt))
    out = model.composite(np.zeros(nt), tau_s, fast_state, v_pa=v_pa, tau_f=tau_f)
    q = np.linalg.solve(arm.K_qq, model.quasi_steady(tau_s)["z_s"].T + fast_state[:model.n_modes])
    for name, row in (("tip", arm.tip_vector), ("v_ps", arm.C_ps[0])):
        expected = row @ q + arm.feedthrough(name, "tau") * (tau_s + tau_f) \
            + arm.feedthrough(name, "v_pa") * v_pa
        np.testing.assert_allclose(out[name], expected, rtol=1e-12)
    # fast output equation: C x_f + D u_f
    y = model.fast.C @ fast_state + model.fast.D @ np.vstack([v_pa, tau_f])
    expected = arm.C_ps[0] @ np.linalg.solve(arm.K_qq, fast_state[:model.n_modes]) \
        + arm.feedthrough("v_ps", "v_pa") * v_pa + arm.feedthrough("v_ps", "tau") * tau_f
    np.testing.assert_allclose(y[0], expected, rtol=1e-10)
    np.testing.assert_array_equal(model.fast_feedthrough("q1"), [0.0, 0.0])
