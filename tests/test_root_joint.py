"""A compliant joint between the hub and the beam root (ArmParameters.root_stiffness, and
a clamp block's root_inertia), checked against the closed-form characteristic equation
of a uniform beam on a rotational spring, not against smartbeam.

With ``y = A cos bx + B sin bx + C cosh bx + D sinh bx``, ``y(0) = 0``,
``EI y''(0) = k_e y'(0)`` and a free end, the determinant of the four conditions is
``-2 [K (1 + cos l cosh l) + l (cos l sinh l - sin l cosh l)]`` with ``K = k_e L / EI``,
``l = beta L``. Hub locked: ``k_e = k`` (a clamped joint, K -> inf, gives the
clamped-free roots; K -> 0 the pinned-free ones). Hub free (inertia I_h): the hub's
``-w^2 I_h theta = k psi`` with ``y'(0) = theta + psi`` gives
``k_e = k w^2 I_h / (w^2 I_h - k)``; a block J on the beam side of the joint subtracts
``w^2 J`` from ``k_e``.
"""

import dataclasses
import math

import numpy as np
import pytest
import references as ref
import scipy.optimize

from smartbeam import ArmParameters, DesignRequirements, FlexibleArm
from smartbeam.design.uncertainty import apply_plant_values, uncertainty_box
from smartbeam.exceptions import ParameterWarning
from smartbeam.model.shapes import clamped_shapes

BARE = ArmParameters.paper().replace(actuator=None, sensor=None)
BEAM = BARE.beam
EI, RHO_A, L = BEAM.bending_stiffness, BEAM.mass_per_length, BEAM.length


def _omega(lam):
    return lam**2 / L**2 * math.sqrt(EI / RHO_A)


def _characteristic(lam, k, hub_inertia=None, root_inertia=0.0):
    w2 = _omega(lam) ** 2
    k_e = k if hub_inertia is None else k * w2 * hub_inertia / (w2 * hub_inertia - k)
    big_k = (k_e - w2 * root_inertia) * L / EI
    c, s, ch, sh = math.cos(lam), math.sin(lam), math.cosh(lam), math.sinh(lam)
    return (big_k * (1 + c * ch) + lam * (c * sh - s * ch)) / ch


def _roots(n, *args):
    """The first ``n`` positive roots, bracketed on a fine grid (poles of k_e skipped)."""
    grid = np.linspace(1e-3, (n + 1) * math.pi + 2, 8000)
    values = np.array([_characteristic(x, *args) for x in grid])
    found = []
    for a, b, va, vb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True):
        if va * vb < 0 and abs(va - vb) < 50:  # a sign change, not a pole of k_e
            found.append(scipy.optimize.brentq(_characteristic, a, b, args=args,
                                               xtol=1e-15))
    return np.array(found[:n])


@pytest.mark.parametrize("big_k", [1e3, 10.0, 1.0, 0.1])
def test_locked_hub_frequencies_solve_the_spring_equation(big_k):
    k = big_k * EI / L
    model = FlexibleArm(BARE.replace(root_stiffness=k), 10).clamped_frequencies()[:5]
    exact = _omega(_roots(5, k)) / (2 * math.pi)
    np.testing.assert_allclose(model, exact, rtol=1e-6)
    assert np.all(model >= exact * (1 - 1e-12))  # Rayleigh-Ritz upper bounds


def test_free_hub_frequencies_with_joint_and_clamp_block():
    k, hub, block = 5.0 * EI / L, 0.1, 2e-3
    arm = FlexibleArm(BARE.replace(root_stiffness=k, root_inertia=block, hub_inertia=hub),
                      10)
    exact = _omega(_roots(4, k, hub, block)) / (2 * math.pi)
    np.testing.assert_allclose(arm.natural_frequencies()[:4], exact, rtol=1e-6)
    # the block rides on the hub's rigid rotation too
    assert arm.rigid_inertia == pytest.approx(hub + BEAM.inertia_about_root + block,
                                              rel=1e-12)


def test_limits_are_clamped_and_pinned_free():
    stiff = FlexibleArm(BARE.replace(root_stiffness=1e9 * EI / L), 6).clamped_frequencies()
    clamped = ref.uniform_beam_frequencies(L, EI, RHO_A, 4)
    np.testing.assert_allclose(stiff[:4], clamped, rtol=1e-6)
    with pytest.warns(ParameterWarning, match="swings on its joint like a pendulum"):
        loose = BARE.replace(root_stiffness=1e-6 * EI / L)
    soft = FlexibleArm(loose, 6).clamped_frequencies()
    pinned = _omega(ref.pinned_free_roots(3)) / (2 * math.pi)
    assert soft[0] < 1e-2 * pinned[0]  # the pendulum on a soft spring
    np.testing.assert_allclose(soft[1:4], pinned, rtol=1e-6)


def test_a_rigid_joint_is_the_clamp_bit_for_bit():
    paper = ArmParameters.paper()
    a, b = FlexibleArm(paper, 4), FlexibleArm(paper.replace(root_stiffness=math.inf), 4)
    for name in ("M", "K", "D", "B_pa", "C_ps", "D_residual"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_static_gains_with_the_joint():
    """A tip force on the spring-mounted cantilever: tip = F L^3 / 3EI + F L^2 / k
    (the mesh's exact static deflection)."""
    k = 2.0 * EI / L
    shapes = clamped_shapes(BARE.replace(root_stiffness=k), 3)
    loads = np.zeros(shapes.mass.shape[0])
    loads[-2] = 1.0
    tip = shapes.static_deflection(loads)[-2]
    assert tip == pytest.approx(L**3 / (3 * EI) + L**2 / k, rel=1e-12)


@pytest.mark.parametrize("value, match", [
    (-1.0, "root_stiffness must be > 0"), (0.0, "root_stiffness must be > 0"),
    (float("nan"), "root_stiffness must be finite"),
])
def test_bad_stiffness_is_named(value, match):
    with pytest.raises(ValueError, match=match):
        BARE.replace(root_stiffness=value)


def test_arm_files_carry_the_joint(tmp_path):
    arm = ArmParameters.paper().replace(root_stiffness=3e3, root_inertia=1e-4)
    for suffix in ("toml", "json"):
        assert ArmParameters.from_file(arm.to_file(tmp_path / f"a.{suffix}")) == arm
    assert "root_stiffness" not in ArmParameters.paper().to_file(tmp_path / "p.toml") \
        .read_text()


def test_calibrate_recovers_the_joint_from_a_tap_test():
    """Clamped frequencies of a uniform beam on a spring (the closed-form roots, not the
    model) with 0.05 % noise: the fit from the datasheet arm (rigid clamp, E 5 % high)
    finds the modulus and the joint inside their intervals."""
    from smartbeam.model.calibration import FrequencyData, calibrate

    true_e, big_k = 72.0e9, 30.0
    ei = true_e * BEAM.width * BEAM.thickness**3 / 12
    k = big_k * ei / L
    lam = _roots(4, k)
    exact = lam**2 / L**2 * math.sqrt(ei / RHO_A) / (2 * math.pi)
    rng = np.random.default_rng(3)
    measured = exact * (1 + 5e-4 * rng.standard_normal(4))
    start = BARE.replace(beam=dataclasses.replace(BEAM, youngs_modulus=76e9))
    result = calibrate(start, FrequencyData(measured, hub="locked", sigma=5e-4 * exact),
                       free=["youngs_modulus", "root_stiffness"], n_modes=8)
    for name, value in (("youngs_modulus", true_e), ("root_stiffness", k)):
        lo, hi = result.intervals[name]
        assert lo <= value <= hi, name
    assert result.values["youngs_modulus"] == pytest.approx(true_e, rel=5e-3)
    assert result.values["root_stiffness"] == pytest.approx(k, rel=5e-2)
    assert result.params.root_stiffness == result.values["root_stiffness"]
    # the calibrated box (for a robust design) holds the joint and contains the truth
    box = uncertainty_box(result.uncertainty, result.params)
    assert "root_stiffness" in box.names
    assert box.contains({"youngs_modulus": true_e, "root_stiffness": k})


def test_a_box_over_the_joint_moves_the_frequencies_with_its_stiffness():
    """Plants across a root_stiffness box: each locked-hub first frequency solves the
    spring equation, and a stiffer joint raises every frequency (Rayleigh), locked hub
    and free hub alike."""
    k_lo, k_hi = 2.0 * EI / L, 50.0 * EI / L
    arm = BARE.replace(root_stiffness=10.0 * EI / L)
    box = uncertainty_box({"root_stiffness": (k_lo, k_hi)}, arm)
    points = [box.point([u]) for u in np.linspace(0.0, 1.0, 4)]
    plants = [FlexibleArm(apply_plant_values(arm, v), 6) for v in points]
    first = np.array([p.clamped_frequencies()[0] for p in plants])
    exact = [_omega(_roots(1, v["root_stiffness"]))[0] / (2 * math.pi) for v in points]
    np.testing.assert_allclose(first, exact, rtol=1e-6)
    assert np.all(np.diff(first) > 0)
    free = np.array([p.natural_frequencies()[:3] for p in plants])
    assert np.all(np.diff(free, axis=0) > 0)
    # the robust design's projection onto the nominal modes: Ritz upper bounds, monotone
    from smartbeam.design.robust_models import project_arm

    basis = FlexibleArm(arm, 3)
    projected = np.array([project_arm(basis, p.params).natural_frequencies()[0]
                          for p in plants])
    assert np.all(projected >= free[:, 0] * (1 - 1e-12))
    assert np.all(np.diff(projected) > 0)
    # a heavier clamp block beyond the joint lowers them (Rayleigh, more kinetic energy)
    blocks = [FlexibleArm(apply_plant_values(arm, {"root_inertia": j}), 6)
              .clamped_frequencies()[0] for j in (0.0, 1e-3, 4e-3)]
    assert np.all(np.diff(blocks) < 0)


def test_a_joint_box_needs_a_joint_and_a_positive_range():
    paper = ArmParameters.paper()
    with pytest.raises(ValueError, match=r"uncertainty\['root_stiffness'\].*rigidly"):
        uncertainty_box({"root_stiffness": (1e3, 2e3)}, paper)
    with pytest.raises(ValueError, match="root_stiffness.*rigidly"):
        apply_plant_values(paper, {"root_stiffness": 1e3})
    assert apply_plant_values(paper, {"root_stiffness": math.inf}) == paper
    joint = paper.replace(root_stiffness=3e3)
    for bad in ((0.0, 3e3), (-1.0, 3e3), (1e3, math.inf)):
        with pytest.raises(ValueError, match="root_stiffness"):
            uncertainty_box({"root_stiffness": bad}, joint)
    with pytest.raises(ValueError, match="root_inertia"):
        uncertainty_box({"root_inertia": (-1e-3, 1e-3)}, joint)
    with pytest.raises(ValueError, match="root_stiffness.*rigidly"):
        DesignRequirements(uncertainty={"root_stiffness": (1e3, 2e3)}).resolve(paper)


def test_the_actuator_does_not_load_the_joint():
    """A patch's couple is internal to the beam (equal and opposite at its edges): its
    moment about the root is zero, so the joint does not turn and the hub-locked static
    gains equal the rigid clamp's (exact, from the mesh)."""
    paper = ArmParameters.paper()
    rigid = FlexibleArm(paper, 3).locked_static_gains("exact")
    joint = FlexibleArm(paper.replace(root_stiffness=50.0), 3).locked_static_gains("exact")
    np.testing.assert_allclose(joint, rigid, rtol=1e-10)


def test_static_correction_is_exact_with_the_joint():
    """The truncation correction keeps the static gain of v_pa -> tip and v_pa -> v_ps
    on a free hub whatever the number of modes (3 modes against 12)."""
    arm = ArmParameters.paper().replace(root_stiffness=200.0, root_inertia=1e-3)
    gains = []
    for n in (3, 12):
        sys = FlexibleArm(arm, n).linear_system()
        i = sys.input_labels.index("v_pa")
        h = sys(1j * 1e-4)  # below every flexible mode; the rigid mode is not excited
        gains.append([h[sys.output_labels.index(o), i].real for o in ("v_ps", "tip")])
    np.testing.assert_allclose(gains[0], gains[1], rtol=1e-6)


def test_a_clamp_block_on_a_rigid_joint_is_hub_inertia():
    """Without a compliant joint the block turns with the hub: the arm equals one whose
    hub is heavier by the block's inertia."""
    paper = ArmParameters.paper()
    block = FlexibleArm(paper.replace(root_inertia=0.02), 5)
    heavier = FlexibleArm(paper.replace(hub_inertia=paper.hub_inertia + 0.02), 5)
    np.testing.assert_allclose(block.natural_frequencies(), heavier.natural_frequencies(),
                               rtol=1e-12)
    np.testing.assert_allclose(block.clamped_frequencies(), heavier.clamped_frequencies(),
                               rtol=1e-12)
    assert block.rigid_inertia == pytest.approx(heavier.rigid_inertia, rel=1e-14)


def test_a_design_over_a_joint_box_holds_at_every_vertex():
    """design_all over a box of the joint's stiffness and clamp block (a 2-mode model, the
    default robust parts): at each vertex numpy's eigenvalues of the fast observer's
    error ``A - L C`` meet the decay rate and damping asked for (and those of the nominal
    fast loop ``A - B_v K``, designed for the nominal arm), and the sampled loop on each
    vertex's own plant is stable; the box does move the models (the stiffness range
    moves the first frequency by more than 5 %)."""
    import warnings

    from smartbeam import build_loop, design_all, split
    from smartbeam.design.robust_models import vertex_models

    k = 20.0 * EI / L
    arm = ArmParameters.paper().replace(root_stiffness=k)
    box = {"root_stiffness": (0.7 * k, 1.4 * k), "root_inertia": (0.0, 2e-4)}
    model = split(FlexibleArm(arm, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        design = design_all(model, uncertainty=box)
    assert set(design.metadata.robust_parts) == {"fast_observer", "sliding_mode"}
    ff, fo = design.fast_feedback, design.fast_observer
    models = vertex_models(model, box)
    assert len(models) == 5  # the nominal and the 4 vertices
    opened = [np.sort(np.abs(np.linalg.eigvals(m.A))) for m in models]
    assert abs(opened[2][0] / opened[1][0] - 1) > 0.05  # k_lo and k_hi: other arms
    checks = [(models[0].A - models[0].B_v @ ff.gain, ff.requirements, "nominal")]
    checks += [(m.A - np.asarray(fo.gain) @ m.C, fo.requirements, m.values) for m in models]
    for a, req, where in checks:
        lam = np.linalg.eigvals(a)
        assert np.max(lam.real) <= -req["decay_rate"] * (1 - 1e-6), where
        assert np.min(-lam.real / np.abs(lam)) >= req["min_damping"] * (1 - 1e-6), where
    for values in uncertainty_box(box, arm).vertices():
        plant = apply_plant_values(arm, values)
        loop = build_loop(design, arm, plant_modes=2, sample_rate=2000.0,
                          plant_params=plant, certify="off")
        z = np.linalg.eigvals(np.asarray(loop.linearized_system().A))
        assert np.max(np.abs(z)) < np.exp(-0.1 / 2000.0), values  # decay above 0.1 1/s
