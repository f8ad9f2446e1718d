"""smartbeam: control design and analysis for a smart single-link flexible arm.

Data flows one way: :class:`ArmParameters` -> :class:`FlexibleArm` ->
:func:`split` -> analysis -> gain design -> simulation.
"""

from .analysis import (
    ModalTable,
    analysis_summary,
    frequency_responses,
    modal_table,
    mode_shape_data,
    pole_zero_data,
)
from .exceptions import (
    DesignInfeasibleError,
    SeparationWarning,
    SimulationDivergedError,
    SmartbeamError,
    SplitError,
)
from .model import FlexibleArm
from .parameters import ArmParameters, Beam, PiezoPatch
from .split import SeparationReport, TwoTimeScaleModel, split

__all__ = [
    "ModalTable",
    "analysis_summary",
    "frequency_responses",
    "modal_table",
    "mode_shape_data",
    "pole_zero_data",
    "ArmParameters",
    "Beam",
    "DesignInfeasibleError",
    "FlexibleArm",
    "PiezoPatch",
    "SeparationReport",
    "SeparationWarning",
    "SimulationDivergedError",
    "SmartbeamError",
    "SplitError",
    "TwoTimeScaleModel",
    "split",
]

__version__ = "0.1.0"
