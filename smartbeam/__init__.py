"""smartbeam: control design and analysis for a smart single-link flexible arm.

Data flows one way: :class:`ArmParameters` -> :class:`FlexibleArm` ->
:func:`split` -> analysis -> gain design -> simulation.
"""

from .alternatives import compare_controllers
from .analysis import (
    ModalTable,
    analysis_summary,
    frequency_responses,
    modal_table,
    mode_shape_data,
    pole_zero_data,
)
from .batch import simulate_batch
from .design import (
    DesignSet,
    FastFeedbackDesign,
    FastFeedbackProblem,
    ObserverDesign,
    SlidingModeDesign,
    design_all,
    design_fast_feedback,
    design_fast_observer,
    design_observer_gains,
    design_sliding_surface,
    design_slow_observer,
    maneuver_initial_set,
)
from .exceptions import (
    DesignInfeasibleError,
    SeparationWarning,
    SimulationDivergedError,
    SmartbeamError,
    SplitError,
)
from .export import export_controller
from .model import FlexibleArm
from .paper import paper_loop, run_paper_case
from .parameters import ArmParameters, Beam, PiezoPatch
from .simulate import CompositeLoop, Disturbances
from .split import SEPARATION_THRESHOLDS, SeparationReport, TwoTimeScaleModel, split
from .studies import monte_carlo, sweep
from .trajectory import QuinticTrajectory

__all__ = [
    "SEPARATION_THRESHOLDS",
    "ArmParameters",
    "Beam",
    "CompositeLoop",
    "DesignInfeasibleError",
    "DesignSet",
    "Disturbances",
    "FastFeedbackDesign",
    "FastFeedbackProblem",
    "FlexibleArm",
    "ModalTable",
    "ObserverDesign",
    "PiezoPatch",
    "QuinticTrajectory",
    "SeparationReport",
    "SeparationWarning",
    "SimulationDivergedError",
    "SlidingModeDesign",
    "SmartbeamError",
    "SplitError",
    "TwoTimeScaleModel",
    "analysis_summary",
    "compare_controllers",
    "design_all",
    "design_fast_feedback",
    "design_fast_observer",
    "design_observer_gains",
    "design_sliding_surface",
    "design_slow_observer",
    "export_controller",
    "frequency_responses",
    "maneuver_initial_set",
    "modal_table",
    "mode_shape_data",
    "monte_carlo",
    "paper_loop",
    "pole_zero_data",
    "run_paper_case",
    "simulate_batch",
    "split",
    "sweep",
]

__version__ = "0.1.0"
