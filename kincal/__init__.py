"""kincal: geometric calibration of machines of any kinematic architecture.

The public API; everything not listed in ``__all__`` may change.
"""

from __future__ import annotations

from kincal.errors import (
    CompensationError,
    ConfigError,
    ConvergenceError,
    IdentifiabilityError,
    KincalError,
    MachineDefinitionError,
    MeasurementFileError,
    OutsideWorkspaceError,
    PluginError,
    PoseError,
    SingularPoseError,
    SolverError,
    UnitError,
    UnknownNameError,
)
from kincal.kinematics import Kinematics, Sensitivity
from kincal.machine_description import Joint, Loop, Machine, Workspace, load_machine
from kincal.parameters import Parameter

__version__ = "0.1.0"

__all__ = [
    "CompensationError",
    "ConfigError",
    "ConvergenceError",
    "IdentifiabilityError",
    "Joint",
    "KincalError",
    "Kinematics",
    "Loop",
    "Machine",
    "MachineDefinitionError",
    "MeasurementFileError",
    "OutsideWorkspaceError",
    "Parameter",
    "PluginError",
    "PoseError",
    "Sensitivity",
    "SingularPoseError",
    "SolverError",
    "UnitError",
    "UnknownNameError",
    "Workspace",
    "load_machine",
]
