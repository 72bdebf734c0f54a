"""kincal: geometric calibration of machines of any kinematic architecture.

The public API; everything not listed in ``__all__`` may change.
"""

from __future__ import annotations

import importlib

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

_LAZY = {
    "Compensation": "kincal.compensation",
    "NcModel": "kincal.compensation",
    "compensate": "kincal.compensation",
    "Experiment": "kincal.experiment",
    "load_experiment": "kincal.experiment",
    "Identification": "kincal.identification",
    "identify": "kincal.identification",
    "SerialCalibration": "kincal.serial_calibration",
    "calibrate": "kincal.serial_calibration",
    "load_serial": "kincal.serial_calibration",
}
"""Public names imported on first use, so that ``import kincal`` (and every CLI call) stays fast."""


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'kincal' has no attribute '{name}'")

__version__ = "0.1.0"

__all__ = [
    "Compensation",
    "CompensationError",
    "ConfigError",
    "ConvergenceError",
    "Experiment",
    "IdentifiabilityError",
    "Identification",
    "Joint",
    "KincalError",
    "Kinematics",
    "Loop",
    "Machine",
    "MachineDefinitionError",
    "MeasurementFileError",
    "NcModel",
    "OutsideWorkspaceError",
    "Parameter",
    "PluginError",
    "PoseError",
    "Sensitivity",
    "SerialCalibration",
    "SingularPoseError",
    "SolverError",
    "UnitError",
    "UnknownNameError",
    "Workspace",
    "calibrate",
    "compensate",
    "identify",
    "load_experiment",
    "load_machine",
    "load_serial",
]
