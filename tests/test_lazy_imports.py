"""python-control (and scipy.signal, scipy.stats, scipy.optimize) and matplotlib imported
at their first use: ``import smartbeam`` needs none of them, a study on the batched engine
no python-control, and every object a user gets is still the library's own."""

import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import control
import numpy as np
import pytest

import smartbeam
from smartbeam import ArmParameters, FlexibleArm, build_loop, split
from smartbeam._lazy import LazyModule
from smartbeam._pickle import StateSpaceData

ROOT = Path(__file__).resolve().parents[1]

#: What ``import smartbeam`` must not import.
HEAVY = ("control", "scipy.signal", "scipy.stats", "scipy.optimize", "matplotlib", "cvxpy")


def _fresh(code):
    """stdout lines of ``code`` run in a fresh interpreter on this checkout."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg", SMARTBEAM_CACHE_DIR="off")
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.splitlines()


def test_import_smartbeam_imports_no_python_control():
    """``import smartbeam`` and the command line import none of HEAVY, and every public
    name is there."""
    lines = _fresh(f"""
        import sys
        import smartbeam, smartbeam.cli
        print([m for m in {HEAVY!r} if m in sys.modules])
        print(all(hasattr(smartbeam, name) for name in smartbeam.__all__))
    """)
    assert lines == ["[]", "True"]


@pytest.mark.slow
def test_a_study_needs_no_python_control(design3, tmp_path):
    """Loading a gains file, building and certifying its loop (its linearised poles) and
    a Monte Carlo study do not import python-control; after that, the models a user asks
    for are python-control's objects (and the poles the same)."""
    gains = tmp_path / "gains.json"
    design3.to_file(gains)
    lines = _fresh(f"""
        import sys, warnings
        warnings.simplefilter("ignore")
        import numpy as np
        from smartbeam import DesignSet, build_loop, monte_carlo
        design = DesignSet.from_file({str(gains)!r})
        loop = build_loop(design, design.params, plant_modes=4, sample_rate=2000.0)
        poles = loop.linearized_poles()
        res = monte_carlo(2, design=design, plant_modes=4, sample_rate=2000.0, t_end=2.6)
        print(len(res), "control" in sys.modules)
        import control
        print(isinstance(loop.plant_system(), control.StateSpace),
              isinstance(loop.model.fast, control.StateSpace),
              isinstance(loop.linearized_system(), control.StateSpace),
              bool(np.all(poles == loop.linearized_poles())))
    """)
    assert lines == ["2 False", "True True True True"]


def test_lazy_module_hands_out_the_module_s_own_objects():
    import matplotlib.figure

    lazy = LazyModule("control")
    assert lazy.StateSpace is control.StateSpace and lazy.ss is control.ss
    assert "StateSpace" in dir(lazy)
    with pytest.raises(AttributeError):
        lazy.no_such_name  # noqa: B018
    assert smartbeam.model.timescale.control.TimeResponseData is control.TimeResponseData
    assert smartbeam.studies.figures.mpl_figure.Figure is matplotlib.figure.Figure


def test_plot_functions_return_matplotlib_figures():
    """The study figures are matplotlib's own Figure objects (through the lazy module)."""
    import matplotlib.figure

    from smartbeam.studies import StudyResult, plot_tip_envelope

    t = np.linspace(0.0, 1.0, 11)
    res = StudyResult([], info={"settings": {"t_f": 0.5}}, trace_time=t,
                      tip_traces=np.outer([1.0, 2.0], np.sin(t)) * 1e-3)
    assert isinstance(plot_tip_envelope(res), matplotlib.figure.Figure)


def test_state_space_data_is_the_system_python_control_builds():
    a, b = np.array([[0.0, 1.0], [-4.0, -0.4]]), np.array([[0.0], [2.0]])
    c, d = np.array([[1.0, 0.0]]), np.array([[0.5]])
    data = StateSpaceData.from_parts(a, b, c, d, inputs=["u"], outputs=["y"],
                                     states=["x1", "x2"], name="g")
    ref = control.ss(a, b, c, d, inputs=["u"], outputs=["y"], states=["x1", "x2"], name="g")
    sys_ = data.system()
    assert sys_ is data.system()  # built once
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(sys_, m), getattr(ref, m))
    assert (sys_.input_labels, sys_.output_labels, sys_.state_labels, sys_.name) == \
        (ref.input_labels, ref.output_labels, ref.state_labels, ref.name)
    assert np.isclose(float(sys_.dcgain()), 0.5 + 2.0 / 4.0)  # C (-A)^-1 B + D
    assert (data.find_input("u"), data.find_output("y"), data.find_output("v")) == (0, 0, None)
    with pytest.raises(ValueError, match="inconsistent state-space shapes"):
        StateSpaceData.from_parts(a, b, c[:, :1], d, inputs=["u"], outputs=["y"],
                                  states=["x1", "x2"])
    with pytest.raises(ValueError, match="one name per"):
        StateSpaceData.from_parts(a, b, c, d, inputs=["u"], outputs=["y"], states=["x1"])
    back = pickle.loads(pickle.dumps(data))  # the fields, not the built system
    assert "_system" not in back.__dict__
    np.testing.assert_array_equal(back.system().A, a)


def test_split_systems_built_at_first_read_are_the_same_and_pickle():
    """slow and fast are built at their first read from slow_data / fast_data (the numbers
    python-control holds, to the bit), and a model pickled before or after reading them
    gives the same systems back."""
    model = split(FlexibleArm(ArmParameters.paper(), 2))
    copy_before = pickle.loads(pickle.dumps(model))
    assert "fast" not in model.__dict__ and "slow" not in model.__dict__
    fast, slow = model.fast, model.slow
    assert isinstance(fast, control.StateSpace) and model.fast is fast
    ref = control.ss(model.fast_data.A, model.fast_data.B, model.fast_data.C,
                     model.fast_data.D)
    np.testing.assert_array_equal(fast.A, ref.A)
    assert fast.input_labels == ["v_pa", "tau_f"] and fast.output_labels == ["v_ps"]
    np.testing.assert_array_equal(slow.B, [[0.0], [1.0 / model.slow_inertia]])
    copy_after = pickle.loads(pickle.dumps(model))
    for other in (copy_before, copy_after):
        for name in ("fast", "slow"):
            for m in "ABCD":
                np.testing.assert_array_equal(getattr(getattr(other, name), m),
                                              getattr(getattr(model, name), m))


def test_loop_plant_system_is_the_arm_s_linear_system(design3):
    loop = build_loop(design3, ArmParameters.paper(), plant_modes=4, sample_rate=2000.0,
                      certify="off")
    arm = loop.plant
    assert loop.plant_data() is arm.linear_data()
    assert loop.plant_system() is arm.linear_system()  # one object, built once
    from smartbeam.loop.assembly import plant_system

    assert plant_system(arm) is loop.plant_system()
    copy = pickle.loads(pickle.dumps(loop))
    np.testing.assert_array_equal(copy.plant_system().A, loop.plant_system().A)
    assert copy.plant_system().output_labels == ["theta", "v_ps", "tip"]
