"""Tests of smartbeam.model.analysis: numbers checked against independent computations."""

import dataclasses
import json
import math
import warnings

import control
import numpy as np
import pytest

from smartbeam import ArmParameters, FlexibleArm, SplitError, split
from smartbeam.model.analysis import (
    CHANNELS,
    ModalTable,
    analysis_summary,
    channel_system,
    default_bandwidth,
    frequency_grid,
    frequency_responses,
    modal_table,
    mode_shape_data,
    pole_zero_data,
)

PAPER = ArmParameters.paper()


@pytest.fixture(scope="module")
def arm():
    return FlexibleArm(PAPER, 3)


@pytest.fixture(scope="module")
def model(arm):
    return split(arm)


@pytest.fixture(scope="module")
def responses(model):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return frequency_responses(model)


def _state_space(arm):
    """A, B, C of eq. (7) built directly from the matrices (not from linear_system)."""
    n = arm.n_modes + 1
    m_inv = np.linalg.inv(arm.M)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-m_inv @ arm.K, -m_inv @ arm.D]])
    b = np.vstack([np.zeros((n, 2)), m_inv @ arm.B])
    c = {
        "theta": np.r_[1.0, np.zeros(2 * n - 1)],
        "v_ps": np.r_[0.0, arm.C_ps[0], np.zeros(n)],
        "tip": np.r_[0.0, arm.tip_vector, np.zeros(n)],
    }
    return a, b, c


def _direct(arm, inp, out, omega):
    """C (j w I - A)^-1 B + D by numpy (D: the arm's truncation correction)."""
    a, b, c = _state_space(arm)
    col = b[:, {"tau": 0, "v_pa": 1}[inp]]
    eye = np.eye(a.shape[0])
    d = arm.feedthrough(out, inp)
    return np.array([c[out] @ np.linalg.solve(1j * w * eye - a, col) + d for w in omega])


def _rigid_inertia(params):
    """M_theta_theta from the geometry: hub + beam + patches + tip mass."""
    beam = params.beam
    inertia = params.hub_inertia + beam.mass_per_length * beam.length**3 / 3
    for patch in params.patches.values():
        inertia += patch.density * patch.width * patch.thickness \
            * (patch.end**3 - patch.start**3) / 3
    return inertia + params.tip_mass * beam.length**2


# ------------------------------------------------------------------ modal table
def test_modal_table_frequencies(arm, model):
    table = modal_table({"full": arm.linear_system(), "slow": model.slow, "fast": model.fast})
    assert table.names == ("full", "slow", "fast")
    free = arm.natural_frequencies()

    full = table.select("full")
    assert len(full) == 2 + arm.n_modes
    rigid = full.wn == 0
    assert rigid.sum() == 2
    np.testing.assert_allclose(full.frequency[~rigid], free, rtol=1e-10)
    np.testing.assert_allclose(full.wn[~rigid], 2 * np.pi * free, rtol=1e-10)
    assert full.pair[~rigid].all() and not full.pair[rigid].any()

    fast = table.select("fast")
    np.testing.assert_allclose(fast.frequency, free, rtol=1e-10)
    assert fast.pair.all()

    slow = table.select("slow")  # the double integrator
    assert len(slow) == 2
    np.testing.assert_array_equal(slow.eigenvalue, [0j, 0j])
    np.testing.assert_array_equal(slow.wn, [0.0, 0.0])
    assert np.isnan(slow.zeta).all() and not slow.pair.any()


@pytest.mark.parametrize("zeta", [0.005, 0.03])
def test_modal_table_damping_is_modal_damping(zeta):
    arm = FlexibleArm(dataclasses.replace(PAPER, modal_damping=zeta), 4)
    model = split(arm)
    for sys in (arm.linear_system(), model.fast):
        rows = modal_table(sys)
        flexible = rows.wn > 0
        np.testing.assert_allclose(rows.zeta[flexible], zeta, rtol=1e-8)
        # zeta = -Re s / |s| and wn = |s| of the eigenvalues numpy finds
        eig = np.linalg.eigvals(sys.A)
        eig = eig[eig.imag > 1e-9]
        np.testing.assert_allclose(np.sort(np.abs(eig)), rows.wn[flexible], rtol=1e-10)


def test_modal_table_real_poles_transfer_function_and_discrete(model):
    g = control.tf([1.0], [1.0, 3.0, 2.0], name="g")  # poles -1, -2
    table = modal_table([g])
    np.testing.assert_allclose(table.eigenvalue, [-1.0, -2.0])
    np.testing.assert_allclose(table.zeta, [1.0, 1.0])
    assert not table.pair.any() and table.names == ("g",)
    # zero-order hold maps s -> exp(s dt) exactly: the table recovers s
    dt = 1e-3
    disc = control.c2d(model.fast, dt)
    np.testing.assert_allclose(modal_table(disc).eigenvalue, modal_table(model.fast).eigenvalue,
                               rtol=1e-9)


def test_modal_table_formats(arm, model):
    table = modal_table([arm.linear_system(), model.slow, model.fast],
                        names=["full", "slow", "fast"])
    text = str(table)
    for word in ("full", "slow", "fast", "(rigid)", "zeta", "[Hz]", "±"):
        assert word in text
    for f in arm.natural_frequencies():
        assert f"{f:.4f}" in text
    data = table.to_dict()
    json.dumps(data, allow_nan=False)  # strict JSON
    assert data["zeta"][0] is None and len(data["system"]) == len(table)
    frame = table.to_pandas()
    assert list(frame.columns) == ["system", "eigenvalue", "wn", "frequency_hz", "zeta", "pair"]
    assert len(frame) == len(table)
    assert isinstance(table, ModalTable) and "rows=" in repr(table)
    with pytest.raises(dataclasses.FrozenInstanceError):
        table.wn = None
    with pytest.raises(ValueError):
        table.wn[0] = 1.0  # read-only


def test_modal_table_bad_input(model):
    with pytest.raises(ValueError, match="names"):
        modal_table([model.slow, model.fast], names=["only one"])
    with pytest.raises(ValueError, match=r"systems\[1\]"):
        modal_table([model.slow, "not a system"])
    with pytest.raises(ValueError, match="name must be one of"):
        modal_table(model.slow).select("fast")


# ----------------------------------------------------------- frequency responses
def test_frequency_responses_structure(responses, model):
    assert list(responses) == list(CHANNELS)
    assert sorted(responses["tau->theta"]) == ["full", "slow"]
    assert sorted(responses["tau->tip"]) == ["fast", "full", "slow"]
    assert sorted(responses["v_pa->v_ps"]) == ["fast", "full"]
    for frds in responses.values():
        for frd in frds.values():
            assert isinstance(frd, control.FrequencyResponseData)
    assert responses["tau->theta"]["full"].sysname == "full model"
    assert responses["tau->theta"]["slow"].sysname == "slow subsystem"
    assert responses["tau->tip"]["slow"].sysname == "slow (quasi-steady)"
    assert responses["v_pa->v_ps"]["fast"].sysname == "fast subsystem"
    assert responses["v_pa->v_ps"]["fast"].input_labels == ["v_pa"]
    assert responses["tau->tip"]["fast"].input_labels == ["tau_f"]


def test_default_grid(responses, model):
    omega = responses["tau->theta"]["full"].omega
    assert omega.size >= 2000 and np.all(np.diff(omega) > 0) and omega[0] > 0
    np.testing.assert_allclose(omega[0], 0.1 * 0.2 * model.slowest_fast_frequency)
    np.testing.assert_allclose(omega[-1], 3 * np.max(model.fast_frequencies))
    # every lightly damped pole is resolved: grid spacing there << half-power width
    zeta = PAPER.modal_damping
    for wn in model.fast_frequencies:
        near = omega[np.abs(omega - wn) < 2 * zeta * wn]
        assert near.size >= 8
    # and the resonance peaks are captured to 1 %
    g = np.abs(responses["v_pa->v_ps"]["full"].complex)
    for wn in model.fast_frequencies:
        band = np.abs(omega - wn) < 0.05 * wn
        fine = np.linspace(0.95 * wn, 1.05 * wn, 20001)
        peak = np.max(np.abs(_direct(model.arm, "v_pa", "v_ps", fine)))
        assert np.max(g[band]) == pytest.approx(peak, rel=0.01)


def test_grid_with_bandwidth(model):
    omega = frequency_grid(model, bandwidth=2.0, num=500)
    assert omega[0] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="bandwidth"):
        frequency_grid(model, bandwidth=-1.0)
    with pytest.raises(ValueError, match="num"):
        frequency_grid(model, num=1)


@pytest.mark.parametrize("channel", CHANNELS)
def test_full_matches_direct_evaluation(responses, arm, channel):
    frd = responses[channel]["full"]
    inp, out = channel.split("->")
    direct = _direct(arm, inp, out, frd.omega)
    np.testing.assert_allclose(frd.complex, direct, rtol=1e-9, atol=1e-14 * np.max(np.abs(direct)))


@pytest.mark.parametrize("channel", ["v_pa->v_ps", "tau->tip"])
def test_fast_is_exact_for_flexible_outputs(responses, channel):
    # For the linear arm, eliminating theta from eq. (7) is exact: the fast subsystem
    # (eq. 10, real time) reproduces every response to the flexible outputs.
    full = responses[channel]["full"].complex
    fast = responses[channel]["fast"].complex
    rel = np.max(np.abs(fast - full) / np.abs(full))
    assert rel < 1e-8


def test_slow_is_rigid_body_and_quasi_steady(responses, arm, model):
    m_tt = _rigid_inertia(PAPER)
    assert arm.M[0, 0] == pytest.approx(m_tt, rel=1e-12)
    frd = responses["tau->theta"]["slow"]
    np.testing.assert_allclose(frd.complex, 1.0 / (m_tt * (1j * frd.omega) ** 2), rtol=1e-12)
    # quasi-steady tip per unit torque: q_s = -K^-1 M_qt / M_tt, plus the static response of
    # the modes left out (the truncation correction)
    q_s = -np.linalg.solve(arm.K_qq, arm.M[1:, 0]) / arm.M[0, 0]
    gain = arm.tip_vector @ q_s + arm.feedthrough("tip", "tau")
    assert gain == pytest.approx(arm.static_gains("exact")[2, 0], rel=1e-12)
    tip = responses["tau->tip"]["slow"]
    np.testing.assert_allclose(tip.complex, gain, rtol=1e-10)
    # ... which is the full model's static limit (hub-frame deflection has a finite DC gain)
    np.testing.assert_allclose(_direct(arm, "tau", "tip", [1e-4]), gain, rtol=1e-6)


def test_full_slow_agree_far_below_first_mode(responses, model):
    frds = responses["tau->theta"]
    omega = frds["full"].omega
    low = omega < 0.05 * model.slowest_fast_frequency
    ratio = frds["full"].complex[low] / frds["slow"].complex[low]
    np.testing.assert_allclose(ratio, 1.0, rtol=0.02)


def test_other_channels_and_arm_input(arm):
    omega = np.logspace(0, 3, 50)
    resp = frequency_responses(arm, omega=omega, channels="tau->v_ps")
    assert sorted(resp["tau->v_ps"]) == ["fast", "full", "slow"]
    np.testing.assert_allclose(resp["tau->v_ps"]["full"].complex,
                               _direct(arm, "tau", "v_ps", omega), rtol=1e-9)
    resp = frequency_responses(arm, omega=omega, channels=["v_pa->theta"])
    assert list(resp["v_pa->theta"]) == ["full"]


def test_bad_channel_lists_allowed(model):
    with pytest.raises(ValueError, match=r"channel must be one of .*'tau->theta'.*'v_pa->v_ps'"):
        frequency_responses(model, channels=["tau->nowhere"])
    with pytest.raises(ValueError, match="channel must be one of"):
        pole_zero_data(model, "v_ps->tau")
    bare = FlexibleArm(dataclasses.replace(PAPER, actuator=None, sensor=None), 2)
    with pytest.raises(ValueError, match=r"\['tau->theta', 'tau->tip'\]"):
        channel_system(bare, "v_pa->v_ps")
    # the default channels of a bare beam are the ones it has
    assert list(frequency_responses(split(bare), omega=[1.0, 10.0])) == ["tau->theta", "tau->tip"]


@pytest.mark.parametrize("omega", [[0.0, 1.0], [-1.0, 2.0], [[1.0, 2.0]], [np.inf], []])
def test_bad_omega(model, omega):
    with pytest.raises(ValueError, match="omega"):
        frequency_responses(model, omega=omega)


def test_bad_model():
    with pytest.raises(ValueError, match="model must be"):
        frequency_responses("arm")
    with pytest.raises(ValueError, match="model must be"):
        pole_zero_data(None, "tau->theta")


@pytest.mark.parametrize("zeta", [0.0, 0.005])
def test_no_warnings(zeta):
    arm = FlexibleArm(dataclasses.replace(PAPER, modal_damping=zeta), 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = split(arm)
        resp = frequency_responses(model)
        for frds in resp.values():
            for frd in frds.values():
                assert np.all(np.isfinite(frd.complex))
        modal_table([arm.linear_system(), model.slow, model.fast])
        for channel in CHANNELS:
            pole_zero_data(model, channel)
        mode_shape_data(arm)
        analysis_summary(model, bandwidth=2.0)


# ---------------------------------------------------------------- pole-zero data
def _interlace(poles, zeros):
    """Kinds ('p'/'z') of the roots above the real axis, in frequency order."""
    roots = sorted([(abs(s), "p") for s in poles if s.imag > 1e-9]
                   + [(abs(s), "z") for s in zeros if s.imag > 1e-9])
    return "".join(kind for _, kind in roots)


@pytest.mark.parametrize(("zeta", "rtol"), [(0.0, 1e-9), (0.005, 1e-6)])
def test_pole_zero_tau_theta(zeta, rtol):
    # The zeros of the collocated tau -> theta are the hub-locked frequencies: exactly
    # without damping; with damping to O(zeta^2) (the modal damping is proportional in
    # the free-hub modes, not in the hub-locked ones).
    arm = FlexibleArm(dataclasses.replace(PAPER, modal_damping=zeta), 3)
    pz = pole_zero_data(arm, "tau->theta")
    assert isinstance(pz, control.PoleZeroData)
    zeros = pz.zeros[pz.zeros.imag > 0]
    np.testing.assert_allclose(np.sort(np.abs(zeros)) / (2 * np.pi), arm.clamped_frequencies(),
                               rtol=rtol)
    poles = pz.poles[pz.poles.imag > 0]
    np.testing.assert_allclose(np.sort(np.abs(poles)) / (2 * np.pi), arm.natural_frequencies(),
                               rtol=1e-10)
    assert np.sum(np.abs(pz.poles) < 1e-9) == 2  # rigid body
    assert _interlace(pz.poles, pz.zeros) == "zp" * arm.n_modes


@pytest.mark.parametrize("n_modes", [3, 6])
def test_collocated_channels_interlace_on_imaginary_axis(n_modes):
    arm = FlexibleArm(dataclasses.replace(PAPER, modal_damping=0.0), n_modes)
    theta = pole_zero_data(arm, "tau->theta")
    piezo = pole_zero_data(arm, "v_pa->v_ps")
    assert _interlace(theta.poles, theta.zeros) == "zp" * n_modes
    # with the (positive) static correction the piezo pair has one zero per mode: the last
    # one above the highest pole; plain truncation has one fewer
    assert _interlace(piezo.poles, piezo.zeros) == "pz" * n_modes
    plain = pole_zero_data(FlexibleArm(arm.params, n_modes, "none"), "v_pa->v_ps")
    assert _interlace(plain.poles, plain.zeros) == "pz" * (n_modes - 1) + "p"
    for pz in (theta, piezo):  # undamped: on the imaginary axis
        for roots in (pz.poles, pz.zeros):
            assert np.all(np.abs(roots.real) <= 1e-7 * np.max(np.abs(roots)))


def test_channel_system(arm):
    g = channel_system(arm, "v_pa->v_ps")
    full = arm.linear_system()
    np.testing.assert_array_equal(g.A, full.A)
    assert g.state_labels == full.state_labels
    assert (g.input_labels, g.output_labels) == (["v_pa"], ["v_ps"])


# ------------------------------------------------------------------ mode shapes
@pytest.mark.parametrize("hub", ["free", "locked"])
def test_mode_shape_data(arm, hub):
    data = mode_shape_data(arm, n=2, hub=hub)
    assert data.hub == hub and data.x.shape == (201,) and data.shapes.shape == (201, 2)
    assert data.x[0] == 0.0 and data.x[-1] == PAPER.beam.length
    np.testing.assert_allclose(data.shapes, arm.mode_shapes(data.x, hub=hub)[:, :2])
    np.testing.assert_allclose(data.shapes[-1], 1.0, rtol=1e-12)
    expected = arm.natural_frequencies() if hub == "free" else arm.clamped_frequencies()
    np.testing.assert_allclose(data.frequencies, expected[:2])
    if hub == "locked":
        np.testing.assert_allclose(data.shapes[0], 0.0, atol=1e-12)  # clamped root


def test_mode_shape_data_bad_input(arm):
    with pytest.raises(ValueError, match="hub must be one of"):
        mode_shape_data(arm, hub="pinned")
    with pytest.raises(ValueError, match="n must be"):
        mode_shape_data(arm, n=4)
    with pytest.raises(ValueError, match="x must be"):
        mode_shape_data(arm, x=[0.0, 2.0])


# ---------------------------------------------------------------------- summary
def test_analysis_summary(model):
    text = analysis_summary(model, bandwidth=3.0)
    assert str(model.separation_report(3.0)) in text
    table = modal_table({"full": model.arm.linear_system(), "slow": model.slow,
                         "fast": model.fast})
    assert str(table) in text
    default = analysis_summary(model)
    assert "default" in default
    assert default_bandwidth(model) == pytest.approx(0.1 * model.slowest_fast_frequency)
    with pytest.raises(SplitError):
        analysis_summary(model, bandwidth=2 * model.slowest_fast_frequency)
    with pytest.raises(ValueError, match="bandwidth"):
        analysis_summary(model, bandwidth=math.nan)
