"""kincal: geometric calibration of machines of any kinematic architecture.

The public API; everything not listed in ``__all__`` may change. ``calibrate`` changed with the
one identification pipeline: ``calibrate(urdf_path, measurements_csv, tip, SerialOptions(...),
validate=...)`` (it was ``calibrate(SerialModel, PreparedData, CalibrationOptions, ...)``); see
``docs/serial-calibration.md``.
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
from kincal.model.kinematics import Kinematics, Sensitivity
from kincal.model.machine import Joint, Loop, Machine, Workspace
from kincal.model.parameters import Parameter
from kincal.plugin.manager import load_machine

_LAZY = {
    "Compensation": "kincal.compensation.strategies",
    "NcModel": "kincal.compensation.strategies",
    "compensate": "kincal.compensation.strategies",
    "correction_table": "kincal.compensation.strategies",
    "compare_strategies": "kincal.compensation.residual_error",
    "poses_from_task": "kincal.model.task_poses",
    "Experiment": "kincal.identification.experiment",
    "load_experiment": "kincal.identification.experiment",
    "FitOptions": "kincal.identification.options",
    "HeldOut": "kincal.identification.pipeline",
    "Identification": "kincal.identification.pipeline",
    "identify": "kincal.identification.pipeline",
    "Plan": "kincal.planning.plan",
    "plan": "kincal.planning.plan",
    "Design": "kincal.planning.design",
    "DesignProblem": "kincal.planning.design",
    "design": "kincal.planning.design",
    "load_design": "kincal.planning.design",
    "MonteCarlo": "kincal.planning.montecarlo",
    "montecarlo": "kincal.planning.montecarlo",
    "DaskExecutor": "kincal.planning.executor",
    "ProcessExecutor": "kincal.planning.executor",
    "InProcessExecutor": "kincal.planning.executor",
    "residual_spread": "kincal.compensation.residual_spread",
    "IdentifiedParameter": "kincal.serial.calibration",
    "SerialCalibration": "kincal.serial.calibration",
    "SerialOptions": "kincal.serial.calibration",
    "calibrate": "kincal.serial.calibration",
    "load_serial": "kincal.serial.calibration",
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
    "DaskExecutor",
    "Design",
    "DesignProblem",
    "Experiment",
    "FitOptions",
    "HeldOut",
    "IdentifiabilityError",
    "Identification",
    "IdentifiedParameter",
    "InProcessExecutor",
    "Joint",
    "KincalError",
    "Kinematics",
    "Loop",
    "Machine",
    "MachineDefinitionError",
    "MeasurementFileError",
    "MonteCarlo",
    "NcModel",
    "OutsideWorkspaceError",
    "Parameter",
    "Plan",
    "PluginError",
    "PoseError",
    "ProcessExecutor",
    "Sensitivity",
    "SerialCalibration",
    "SerialOptions",
    "SingularPoseError",
    "SolverError",
    "UnitError",
    "UnknownNameError",
    "Workspace",
    "calibrate",
    "compare_strategies",
    "compensate",
    "correction_table",
    "design",
    "identify",
    "load_design",
    "load_experiment",
    "load_machine",
    "load_serial",
    "montecarlo",
    "plan",
    "poses_from_task",
    "residual_spread",
]
