"""The observer designs re-use their LMI problem (OBSERVER_ENGINES): a design through a
kept engine, whose cvxpy Parameters were set by other designs before, gives the gain of a
problem built anew, and its error poles (numpy eigenvalues of A - L C) are in the region."""

import numpy as np
import pytest
from box_models import region

from smartbeam import ArmParameters, FlexibleArm, split
from smartbeam.design.lmi import RegionEngine
from smartbeam.design.observer_gains import (
    OBSERVER_ENGINES,
    ObserverEngines,
    design_fast_observer,
    design_slow_observer,
)
from smartbeam.design.robust_models import vertex_models


@pytest.fixture(scope="module")
def model():
    return split(FlexibleArm(ArmParameters.paper(), 2))


@pytest.fixture()
def engines():
    """The kept engines, emptied before and after the test."""
    OBSERVER_ENGINES.clear()
    yield OBSERVER_ENGINES
    OBSERVER_ENGINES.clear()


def fast_pair(model):
    a = np.asarray(model.fast.A)
    c = np.asarray(model.fast.C)[[model.fast.output_labels.index("v_ps")]]
    return a, c


def assert_error_poles_in(obs, a, c, decay_rate, min_damping):
    decay, zeta, _ = region(np.linalg.eigvals(a - obs.gain @ c))
    assert decay >= decay_rate * (1 - 1e-6)
    assert zeta >= min_damping - 1e-6


def assert_same_gain(reused, fresh):
    assert np.allclose(reused.gain, fresh.gain, rtol=1e-8,
                       atol=1e-8 * np.max(np.abs(fresh.gain)))


@pytest.mark.parametrize("objective", ["min_gain", "feasibility"])
def test_kept_engine_gives_the_fresh_problems_gain(model, engines, objective):
    a, c = fast_pair(model)
    spec = dict(min_damping=0.1, objective=objective)
    fresh_slow = design_fast_observer(model, decay_rate=8.0, **spec)
    assert (engines.misses, engines.hits) == (1, 0)
    # the same engine and problem, its decay-rate Parameter set to 20 then back to 8
    reused_fast = design_fast_observer(model, decay_rate=20.0, **spec)
    reused_slow = design_fast_observer(model, decay_rate=8.0, **spec)
    assert (engines.misses, engines.hits) == (1, 2) and len(engines) == 1
    assert_same_gain(reused_slow, fresh_slow)
    engines.clear()
    fresh_fast = design_fast_observer(model, decay_rate=20.0, **spec)
    assert engines.misses == 1
    assert_same_gain(reused_fast, fresh_fast)
    for obs, rate in ((reused_slow, 8.0), (reused_fast, 20.0)):
        assert_error_poles_in(obs, a, c, rate, 0.1)


def test_rigid_body_observer_is_kept_per_decay_rate(model, engines):
    """The slow observer's A = [[0, 1], [0, 0]] has no nonzero eigenvalue: its problem's
    time scale is the decay rate, so each decay rate has its own engine."""
    a, c = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[1.0, 0.0]])
    fresh = design_slow_observer(model, decay_rate=3.0, min_damping=0.7)
    design_slow_observer(model, decay_rate=5.0, min_damping=0.7)
    reused = design_slow_observer(model, decay_rate=3.0, min_damping=0.7)
    assert (engines.misses, engines.hits) == (2, 1)
    assert_same_gain(reused, fresh)
    assert_error_poles_in(reused, a, c, 3.0, 0.7)
    # s^2 + l1 s + l2 has the error poles
    assert np.allclose(np.sort_complex(np.roots([1.0, *reused.gain[:, 0]])),
                       np.sort_complex(reused.error_poles))


def test_engines_are_kept_by_system_and_bounded():
    a = np.array([[0.0, 1.0], [-4.0, -0.1]])
    c = np.array([[1.0, 0.0]])
    kept = ObserverEngines(maxsize=2)
    first, _ = kept.get(RegionEngine, a, c, 1.0, ())
    assert kept.get(RegionEngine, a.copy(), c.copy(), 7.0, ())[0] is first  # omega from A
    assert kept.get(RegionEngine, a, 2 * c, 1.0, ())[0] is not first  # another output row
    kept.get(RegionEngine, a + 1e-15, c, 1.0, ())  # another matrix: the oldest is dropped
    assert len(kept) == 2 and (kept.misses, kept.hits) == (3, 1)
    assert kept.get(RegionEngine, a, c, 1.0, ())[0] is not first
    never = ObserverEngines(maxsize=0)
    never.get(RegionEngine, a, c, 1.0, ())
    assert len(never) == 0 and never.get(RegionEngine, a, c, 1.0, ())[0] is not first
    with pytest.raises(ValueError, match="maxsize"):
        ObserverEngines(maxsize=-1)


def test_kept_vertex_engine_gives_the_fresh_problems_gain(engines):
    """One Lyapunov matrix per vertex (the extended LMIs): the box's models are part of
    the kept system; the gain keeps the region on every vertex model."""
    model = split(FlexibleArm(ArmParameters.paper(), 1))
    box = {"tip_mass": (0.0, 0.1)}
    spec = dict(min_damping=0.05, uncertainty=box, lyapunov="vertex")
    fresh = design_fast_observer(model, decay_rate=2.0, **spec)
    design_fast_observer(model, decay_rate=4.0, **spec)
    reused = design_fast_observer(model, decay_rate=2.0, **spec)
    assert (engines.misses, engines.hits) == (1, 2)
    assert_same_gain(reused, fresh)
    design_fast_observer(model, decay_rate=2.0, min_damping=0.05, uncertainty=box)
    assert engines.misses == 2  # the common-matrix engine is another one
    for vm in vertex_models(model, box):
        assert_error_poles_in(reused, vm.A, vm.C, 2.0, 0.05)
