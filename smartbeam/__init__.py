"""smartbeam: control design and analysis for a smart single-link flexible arm.

Data flows one way, one subpackage per stage: :mod:`smartbeam.model`
(:class:`ArmParameters` -> :class:`FlexibleArm` -> :func:`split` -> analysis) ->
:mod:`smartbeam.design` (LMI gains) -> :mod:`smartbeam.loop` (laws, observers,
sampled-data loops) -> :mod:`smartbeam.studies`; :mod:`smartbeam.report` holds the
paper's case. Every public name is re-exported here.
"""

from ._json import FileFormatError
from .design import (
    DEFAULT_REQUIREMENTS,
    DesignSet,
    FastFeedbackDesign,
    FastFeedbackProblem,
    ObserverDesign,
    SlidingModeDesign,
    default_design,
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
    MarginalLoopWarning,
    SeparationWarning,
    SimulationDivergedError,
    SmartbeamError,
    SplitError,
    UnstableLoopError,
)
from .loop import (
    METRIC_NAMES,
    CompensatorLoop,
    CompositeLoop,
    Disturbances,
    LoopCertificate,
    build_loop,
    certify_loop,
    export_controller,
    recommend_design_modes,
    response_metrics,
    run_metrics,
    simulate_batch,
)
from .model import (
    SEPARATION_THRESHOLDS,
    ArmParameters,
    Beam,
    FlexibleArm,
    ModalTable,
    PiezoPatch,
    SeparationReport,
    TwoTimeScaleModel,
    analysis_summary,
    frequency_responses,
    modal_table,
    mode_shape_data,
    pole_zero_data,
    split,
)
from .report import paper_loop, run_paper_case
from .studies import compare_controllers, monte_carlo, sweep
from .trajectory import QuinticTrajectory

__all__ = [
    "DEFAULT_REQUIREMENTS",
    "METRIC_NAMES",
    "SEPARATION_THRESHOLDS",
    "ArmParameters",
    "Beam",
    "CompensatorLoop",
    "CompositeLoop",
    "DesignInfeasibleError",
    "DesignSet",
    "Disturbances",
    "FastFeedbackDesign",
    "FastFeedbackProblem",
    "FileFormatError",
    "FlexibleArm",
    "LoopCertificate",
    "MarginalLoopWarning",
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
    "UnstableLoopError",
    "analysis_summary",
    "build_loop",
    "certify_loop",
    "compare_controllers",
    "default_design",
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
    "recommend_design_modes",
    "response_metrics",
    "run_metrics",
    "run_paper_case",
    "simulate_batch",
    "split",
    "sweep",
]

__version__ = "0.1.0"
