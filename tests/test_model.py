"""FlexibleArm: API, signs, normalisation invariance, damping, bad input.

Accuracy against exact and finite-element references is in test_accuracy.py.
"""

import dataclasses
import warnings

import control
import numpy as np
import pytest
import scipy.sparse.linalg

from smartbeam import ArmParameters, FlexibleArm
from smartbeam.model.arm import RESIDUAL_OUTPUTS
from smartbeam.model.shapes import MAX_MODES, clamped_shapes, sections


@pytest.fixture(scope="module")
def paper():
    return ArmParameters.paper()


@pytest.fixture(scope="module")
def arm(paper):
    return FlexibleArm(paper, 4)


def test_linear_system_signals(arm):
    sys = arm.linear_system()
    assert isinstance(sys, control.StateSpace)
    assert sys.input_labels == ["tau", "v_pa"]
    assert sys.output_labels == ["theta", "v_ps", "tip"]
    assert sys.state_labels[:2] == ["theta", "q1"] and sys.state_labels[5] == "theta_dot"
    assert sys.nstates == 2 * (arm.n_modes + 1)


def test_bare_beam_drops_piezo_signals(paper):
    bare = FlexibleArm(dataclasses.replace(paper, actuator=None, sensor=None), 3)
    sys = bare.linear_system()
    assert sys.input_labels == ["tau"] and sys.output_labels == ["theta", "tip"]
    assert not bare.B_pa.any() and not bare.C_ps.any()


def test_rigid_inertia_by_hand(paper, arm):
    beam, patch = paper.beam, paper.actuator
    by_hand = (paper.hub_inertia + beam.mass_per_length * beam.length**3 / 3
               + 2 * patch.density * patch.width * patch.thickness * patch.length**3 / 3)
    assert arm.rigid_inertia == pytest.approx(by_hand, rel=1e-12)


def test_tip_mass_adds_m_l_squared(paper, arm):
    heavy = FlexibleArm(dataclasses.replace(paper, tip_mass=0.25), 4)
    assert heavy.rigid_inertia - arm.rigid_inertia == pytest.approx(0.25 * 1.0**2, rel=1e-12)
    assert np.all(heavy.natural_frequencies() < arm.natural_frequencies())


def test_section_stiffness_of_the_symmetric_stack(paper):
    beam, patch = paper.beam, paper.actuator
    root = sections(paper)[0]
    arm_ = (beam.thickness + patch.thickness) / 2
    expected = beam.bending_stiffness + 2 * patch.youngs_modulus * (
        patch.width * patch.thickness**3 / 12 + patch.width * patch.thickness * arm_**2)
    assert root.neutral_axis == pytest.approx(0.0, abs=1e-15)
    assert root.bending_stiffness == pytest.approx(expected, rel=1e-12)
    assert root.moment_arms == pytest.approx({"actuator": arm_, "sensor": -arm_})


def test_piezo_matrices_match_formula(paper, arm):
    """B_pa = e31 w_p (t_b+t_p)/2 * delta phi', C_ps = -B_pa / C_p (PHYSICS.md)."""
    patch = paper.actuator
    k_a = patch.e31 * patch.width * (paper.beam.thickness + patch.thickness) / 2
    slope = arm.shape_functions([0.2, 0.0], derivative=1)
    assert arm.B_pa[:, 0] == pytest.approx(k_a * (slope[0] - slope[1]), rel=1e-12)
    assert arm.C_ps[0] == pytest.approx(-arm.B_pa[:, 0] / paper.sensor.capacitance, rel=1e-12)


def test_sensor_polarity_flips_the_reading(paper, arm):
    flipped = dataclasses.replace(paper, sensor=dataclasses.replace(paper.sensor, polarity=-1))
    assert FlexibleArm(flipped, 4).C_ps == pytest.approx(-arm.C_ps)


def test_damping_gives_every_flexible_mode_zeta(paper):
    arm = FlexibleArm(dataclasses.replace(paper, modal_damping=0.02), 5)
    poles = arm.linear_system().poles()
    flexible = poles[np.abs(poles) > 1e-6]
    zeta = -flexible.real / np.abs(flexible)
    assert zeta == pytest.approx(0.02, rel=1e-9)
    # undamped frequencies are those of the free-hub modes
    wn = np.sort(np.abs(flexible[flexible.imag > 0]))
    assert wn / (2 * np.pi) == pytest.approx(arm.natural_frequencies(), rel=1e-9)
    # the hub equation carries no damping (the rigid mode is undamped)
    assert not arm.D[0].any() and not arm.D[:, 0].any()
    assert np.allclose(arm.D, arm.D.T)


def test_physical_responses_do_not_depend_on_normalisation(paper):
    mass = FlexibleArm(paper, 4)
    tip = FlexibleArm(paper, 4, normalization="tip")
    assert tip.tip_vector == pytest.approx(np.ones(4))
    omega = np.array([3.0, 30.0, 300.0])
    a = mass.linear_system().frequency_response(omega).complex
    b = tip.linear_system().frequency_response(omega).complex
    assert np.allclose(a, b, rtol=1e-8, atol=0)
    assert tip.natural_frequencies() == pytest.approx(mass.natural_frequencies(), rel=1e-12)


def test_mass_normalised_shapes(arm):
    assert arm.M_qq == pytest.approx(np.eye(arm.n_modes), abs=1e-10)
    # the shapes are clamped eigenmodes: K_qq is diagonal up to the eigen-solver's
    # accuracy, relative to sqrt(K_ii K_jj)
    omega_c = 2 * np.pi * arm.clamped_frequencies()
    scale = np.sqrt(np.outer(np.diag(arm.K_qq), np.diag(arm.K_qq)))
    assert np.abs(arm.K_qq - np.diag(omega_c**2)) / scale == pytest.approx(
        np.zeros_like(scale), abs=1e-7)


def test_shape_functions_clamped_and_smooth(arm):
    at_root = arm.shape_functions([0.0])
    slope_at_root = arm.shape_functions([0.0], derivative=1)
    assert not at_root.any() and not slope_at_root.any()
    # slope is the derivative of deflection (independent check by finite differences)
    x = np.array([0.05, 0.13, 0.31, 0.52, 0.77, 0.95])  # away from the step at 0.2 m,
    h = 1e-6                                           # where the curvature jumps
    numeric = (arm.shape_functions(x + h) - arm.shape_functions(x - h)) / (2 * h)
    assert np.allclose(numeric, arm.shape_functions(x, derivative=1), rtol=1e-6, atol=1e-6)


def test_mode_shapes_unit_tip(arm):
    x = np.linspace(0, 1, 11)
    for hub in ("free", "locked"):
        shapes = arm.mode_shapes(x, hub=hub)
        assert shapes.shape == (11, arm.n_modes)
        assert shapes[-1] == pytest.approx(np.ones(arm.n_modes))
    with pytest.raises(ValueError, match="hub"):
        arm.mode_shapes(x, hub="floating")
    with pytest.raises(ValueError, match="x must lie"):
        arm.shape_functions([1.5])


@pytest.mark.parametrize("bad", [0, -1, MAX_MODES + 1, 2.5, "3", True, None])
def test_bad_mode_count(paper, bad):
    with pytest.raises(ValueError, match=f"n_modes must be an integer from 1 to {MAX_MODES}"):
        FlexibleArm(paper, bad)


def test_bad_arguments(paper):
    with pytest.raises(ValueError, match="normalization"):
        FlexibleArm(paper, 3, normalization="unit")
    with pytest.raises(ValueError, match="params must be an ArmParameters"):
        FlexibleArm({"hub_inertia": 1}, 3)


def test_no_warnings_building(paper):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FlexibleArm(paper, 30).linear_system()


def test_absolute_tip_is_non_minimum_phase(paper):
    """tau -> L theta + w(L) is non-collocated: it has a right-half-plane zero, while the
    hub-frame tip deflection and the collocated tau -> theta do not (PHYSICS.md)."""
    arm = FlexibleArm(dataclasses.replace(paper, modal_damping=0.0), 4)
    sys = arm.linear_system(absolute_tip=True)
    assert sys.output_labels[-1] == "y_tip"
    zeros_abs = control.zeros(sys[sys.output_labels.index("y_tip"), 0])
    zeros_theta = control.zeros(sys[0, 0])
    assert np.max(zeros_abs.real) > 1.0          # a real RHP zero (72 rad/s here)
    assert np.max(np.abs(zeros_theta.real)) < 1e-6 * np.max(np.abs(zeros_theta))


# ------------------------------------------------------------------ truncation correction
def test_correction_default_and_none(paper):
    arm = FlexibleArm(paper, 3)
    assert arm.correction == "static"
    assert arm.D_residual.shape == (4, 2)
    sys = arm.linear_system(absolute_tip=True)
    rows = [RESIDUAL_OUTPUTS.index(o) for o in sys.output_labels]
    np.testing.assert_array_equal(sys.D, arm.D_residual[rows])
    assert not arm.D_residual[0].any()  # the hub row has no feedthrough
    assert arm.feedthrough("v_ps", "v_pa") > 0 and arm.feedthrough("theta", "tau") == 0.0
    plain = FlexibleArm(paper, 3, correction="none")
    assert not plain.D_residual.any() and not plain.linear_system().D.any()
    # the correction changes nothing but D
    for name in ("M", "K", "D", "B_pa", "C_ps", "tip_vector"):
        np.testing.assert_array_equal(getattr(arm, name), getattr(plain, name))
    np.testing.assert_array_equal(arm.natural_frequencies(), plain.natural_frequencies())
    np.testing.assert_array_equal(arm.clamped_frequencies(), plain.clamped_frequencies())
    np.testing.assert_array_equal(sys.A, plain.linear_system(absolute_tip=True).A)
    with pytest.raises(ValueError, match="read-only"):
        arm.D_residual[1, 1] = 0.0


def test_residual_is_exact_minus_truncated(paper):
    arm = FlexibleArm(paper, 5)
    residual = arm.static_gains("exact") - arm.static_gains("truncated")
    np.testing.assert_allclose(arm.D_residual[1:], residual[1:], rtol=1e-14, atol=0)
    # y_tip = L theta + tip: its residual carries L times the hub-angle residual (both are
    # differences exact - truncated: equal to round-off of the gains they are taken from)
    length = paper.beam.length
    scale = np.abs(arm.static_gains("exact")[3])
    np.testing.assert_array_less(
        np.abs(arm.D_residual[3] - (length * residual[0] + residual[2])), 1e-14 * scale)
    # collocated compliance of the modes left out is positive and falls with n
    values = [FlexibleArm(paper, n).feedthrough("v_ps", "v_pa") for n in (1, 3, 10, 40)]
    assert np.all(np.diff(values) < 0) and values[-1] > 0


def test_residual_does_not_depend_on_normalisation(paper):
    a = FlexibleArm(paper, 4)
    b = FlexibleArm(paper, 4, normalization="tip")
    # the residual is a difference (exact - retained): compare to round-off of the exact gains
    scale = np.abs(a.static_gains("exact"))
    assert np.all(np.abs(a.D_residual - b.D_residual) <= 1e-12 * scale)


def test_bare_beam_and_missing_patches(paper):
    bare = FlexibleArm(dataclasses.replace(paper, actuator=None, sensor=None), 3)
    assert not bare.D_residual[:, 1].any() and not bare.D_residual[1].any()
    assert bare.D_residual[2, 0] != 0.0  # tau -> tip still has its residual
    assert bare.linear_system().D.shape == (2, 1)
    sensor_only = FlexibleArm(dataclasses.replace(paper, actuator=None), 3)
    assert sensor_only.feedthrough("v_ps", "tau") != 0.0
    assert not sensor_only.D_residual[:, 1].any()


def test_inband_correction(paper):
    arm = FlexibleArm(paper, 3, "inband")
    static = FlexibleArm(paper, 3)
    assert arm.correction_bandwidth == pytest.approx(2 * np.pi * arm.natural_frequencies()[-1])
    # the band mean of 1/(omega^2 - w^2) exceeds 1/omega^2: a larger compliance
    assert arm.feedthrough("v_ps", "v_pa") > static.feedthrough("v_ps", "v_pa")
    narrow = FlexibleArm(paper, 3, "inband", correction_bandwidth=1.0)
    np.testing.assert_allclose(narrow.D_residual, static.D_residual, rtol=1e-4)
    with pytest.raises(ValueError, match="below the first mode left out"):
        FlexibleArm(paper, 3, "inband", correction_bandwidth=2 * np.pi * 200.0)
    assert FlexibleArm(paper, 3).correction_bandwidth is None


def test_bad_correction(paper):
    with pytest.raises(ValueError, match="correction must be one of"):
        FlexibleArm(paper, 3, correction="dynamic")
    for bad in (0.0, -1.0, np.nan, "wide", True):
        with pytest.raises(ValueError, match="correction_bandwidth"):
            FlexibleArm(paper, 3, "inband", correction_bandwidth=bad)
    arm = FlexibleArm(paper, 3)
    with pytest.raises(ValueError, match="output must be one of"):
        arm.feedthrough("q1", "tau")
    with pytest.raises(ValueError, match="input must be one of"):
        arm.feedthrough("tip", "v_ps")
    with pytest.raises(ValueError, match="which must be"):
        arm.static_gains("modal")


def test_exact_static_deflection_matches_sparse_solve(paper):
    """ClampedShapes.static_deflection (moment integration) against a sparse LU solve of the
    clamped mesh stiffness (which loses ~1e-8 to the N^4 conditioning)."""
    params = dataclasses.replace(paper, tip_mass=0.1, tip_inertia=1e-3)
    shapes = clamped_shapes(params, 3)
    loads = np.random.default_rng(1).standard_normal((shapes.mass.shape[0], 2))
    u = shapes.static_deflection(loads)
    v = scipy.sparse.linalg.spsolve(shapes.stiffness[2:, 2:].tocsc(), loads[2:])
    assert not u[:2].any()
    assert np.max(np.abs(u[2:] - v)) < 1e-6 * np.max(np.abs(u))
    np.testing.assert_array_equal(shapes.static_deflection(loads[:, 0]), u[:, 0])
    # a tip force on the uniform part: F L^3 / 3 EI + the stiff root segment's share
    f = np.zeros(shapes.mass.shape[0])
    f[-2] = 1.0
    tip = shapes.static_deflection(f)[-2]
    ei = [s.bending_stiffness for s in sections(params)]
    # by hand: M(x) = L - x, w(L) = int_0^L (L - x)^2 / EI(x) dx over the two segments
    exact = ((1.0**3 - 0.8**3) / 3) / ei[0] + (0.8**3 / 3) / ei[1]
    assert tip == pytest.approx(exact, rel=1e-12)


def test_mesh_matrices_are_the_textbook_hermite_assembly(paper):
    """The assembled mass and stiffness against the textbook Hermite-cubic element matrices
    (written out here) summed by scipy's own COO assembly, with the payload on the tip
    DOFs: equal to the last bit (at most two terms meet in an entry)."""
    for params in (paper, dataclasses.replace(paper, tip_mass=0.0),
                   dataclasses.replace(paper, tip_mass=0.2, hub_inertia=0.02)):
        shapes = clamped_shapes(params, 3)
        nodes, ei = shapes.nodes, shapes.element_stiffness
        h = np.diff(nodes)
        n_dof = 2 * nodes.size
        rows, cols, k_data, m_data = [], [], [], []
        rho_a = {s.start: s.mass_per_length for s in sections(params)}
        starts = np.array(sorted(rho_a))
        for e, (le, eie) in enumerate(zip(h, ei, strict=True)):
            mid = 0.5 * (nodes[e] + nodes[e + 1])
            mass_per_length = rho_a[starts[np.searchsorted(starts, mid) - 1]]
            k_el = eie / le**3 * np.array([[12, 6 * le, -12, 6 * le],
                                           [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                                           [-12, -6 * le, 12, -6 * le],
                                           [6 * le, 2 * le**2, -6 * le, 4 * le**2]])
            m_el = mass_per_length * le / 420 * np.array(
                [[156, 22 * le, 54, -13 * le], [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                 [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le**2, -22 * le, 4 * le**2]])
            dofs = 2 * e + np.arange(4)
            rows.append(np.repeat(dofs, 4))
            cols.append(np.tile(dofs, 4))
            k_data.append(k_el.ravel())
            m_data.append(m_el.ravel())
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        k_ref = scipy.sparse.coo_matrix((np.concatenate(k_data), (rows, cols)),
                                        shape=(n_dof, n_dof)).toarray()
        m_ref = scipy.sparse.coo_matrix((np.concatenate(m_data), (rows, cols)),
                                        shape=(n_dof, n_dof)).toarray()
        m_ref[-2, -2] += params.tip_mass
        m_ref[-1, -1] += params.tip_inertia
        for got, ref in ((shapes.stiffness, k_ref), (shapes.mass, m_ref)):
            got = got.toarray()
            assert np.max(np.abs(got - ref)) <= 4e-16 * np.max(np.abs(ref))
            assert np.array_equal(got != 0, ref != 0)


@pytest.mark.parametrize("root_stiffness", [np.inf, 1e3])
def test_flexibility_of_a_vector_is_that_of_its_column(root_stiffness):
    """The Lanczos iteration applies the static flexibility to vectors, static_deflection
    to columns: the same numbers, to the bit (and K times them gives the loads back)."""
    from smartbeam.model import shapes

    params = ArmParameters.paper().replace(root_stiffness=root_stiffness)
    shp = shapes.clamped_shapes(params, 3)
    skip = 2 if np.isinf(root_stiffness) else 1  # clamped DOFs
    if np.isinf(root_stiffness):
        op = shapes._FlexibilityOperator(shp.nodes, shp.element_stiffness)
    else:
        op = shapes._SpringRootFlexibility(shp.nodes, shp.element_stiffness, root_stiffness)
    loads = np.random.default_rng(1).standard_normal(shp.mass.shape[0] - skip)
    u = op.solve(loads)
    assert np.array_equal(u, op.solve(loads[:, None])[:, 0])
    k = shp.stiffness.toarray()[skip:, skip:]
    if not np.isinf(root_stiffness):
        k[0, 0] += root_stiffness
    # the residual on the scale of the products it cancels (K is ill-conditioned)
    assert np.max(np.abs(k @ u - loads)) <= 1e-12 * np.max(np.abs(k) @ np.abs(u))


def _drawn_arms(paper, count, seed):
    """Arms a study draws: beam modulus and density, payload, hub and d31 varied."""
    from smartbeam.design.uncertainty import apply_plant_values

    rng = np.random.default_rng(seed)
    return [apply_plant_values(paper, {
        "youngs_modulus": paper.beam.youngs_modulus * rng.uniform(0.9, 1.1),
        "density": paper.beam.density * rng.uniform(0.95, 1.05),
        "tip_mass": rng.uniform(0.0, 0.2), "tip_inertia": rng.uniform(0.0, 1e-4),
        "hub_inertia": paper.hub_inertia * rng.uniform(0.8, 1.2),
        "d31": paper.actuator.d31 * rng.uniform(0.9, 1.1)}) for _ in range(count)]


def test_batched_eigen_solves_are_the_mesh_modes(paper):
    """clamped_shapes_batch: every arm's shapes solve its own mesh eigenproblem
    K u = omega^2 M u (to round-off of the products), are M-orthonormal, and equal the
    arm's own clamped_shapes to round-off -- arms on one mesh (solved together, more than
    one chunk of them), a compliant root and another beam length (each alone)."""
    from smartbeam.model import shapes

    arms = _drawn_arms(paper, shapes._BATCH_ARMS + 3, seed=3)
    arms.insert(4, paper.replace(root_stiffness=1e3))
    arms.insert(7, paper.replace(beam=dataclasses.replace(paper.beam, length=0.8)))
    batch = shapes.clamped_shapes_batch(arms, 6)
    for params, got in zip(arms, batch, strict=True):
        skip = 2 if params.rigid_root else 1
        k = got.stiffness.tolil()
        if not params.rigid_root:
            k[1, 1] += params.root_stiffness
        k, m, u = k.tocsr()[skip:, skip:], got.mass.tocsr()[skip:, skip:], got.nodal[skip:]
        scale = abs(k) @ np.abs(u)  # the residual on the scale of the products it cancels
        assert np.max(np.abs(k @ u - (m @ u) * got.omega**2) / np.max(scale, axis=0)) < 1e-9
        assert np.max(np.abs(u.T @ (m @ u) - np.eye(6))) < 1e-13
        one = clamped_shapes(params, 6)
        assert np.max(np.abs(got.nodal - one.nodal)) <= 1e-12 * np.max(np.abs(one.nodal))
        assert np.allclose(got.omega, one.omega, rtol=1e-11, atol=0)
        assert np.array_equal(got.nodes, one.nodes)


def test_many_arms_equal_one_by_one(paper):
    """FlexibleArm.many equals FlexibleArm of each arm to round-off (matrices, frequencies,
    feedthrough; the static residual is a difference of gains ~1e5 times larger, so its
    round-off is relative to them), and refuses what FlexibleArm refuses."""
    arms = _drawn_arms(paper, 12, seed=5)
    for got, params in zip(FlexibleArm.many(arms, 5), arms, strict=True):
        one = FlexibleArm(params, 5)
        for name in ("M", "K", "D", "B_pa", "C_ps", "tip_vector"):
            ref = getattr(one, name)
            assert np.max(np.abs(getattr(got, name) - ref)) <= 1e-13 * np.max(np.abs(ref))
        assert np.allclose(got.natural_frequencies(), one.natural_frequencies(), rtol=1e-13,
                           atol=0)
        gains = np.abs(one.static_gains("exact")).max()
        assert np.max(np.abs(got.D_residual - one.D_residual)) <= 1e-13 * gains
        assert got.params is params and got.correction == "static"
    with pytest.raises(TypeError, match=r"params_seq\[1\]"):
        FlexibleArm.many([paper, "paper"], 3)
    with pytest.raises(ValueError, match="n_modes"):
        FlexibleArm.many([paper], 0)
