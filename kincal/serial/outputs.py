"""The outputs of ``kincal calibrate``: the calibrated robot URDF, its frames, ``experiment.yaml``, ``results.json``, ``report.html``.

- ``ROBOT.urdf`` (the robot's file name): the identified constant errors folded into the joint
  origins (:func:`kincal.compensation.urdf_export.calibrated_urdf`); root, links, joints,
  limits and meshes are the input's (kincal's frames removed, if it had them), so it replaces
  the robot's URDF in ROS, MoveIt, pinocchio;
- ``frames.yaml``: the identified ``instrument`` frame (in the robot's root) and ``target``
  frame (in the tip) (:mod:`kincal.serial.frames`, schema there);
- ``ROBOT_with_frames.urdf``: the calibrated robot with the two frames as fixed leaf links, so
  that any URDF library's transform ``instrument -> target`` is the calibrated model's reading;
- ``calibration_offsets.yaml``: the identified errors as ROS robot_calibration's offsets to the
  input URDF (:mod:`kincal.serial.offsets`);
- ``experiment.yaml``: the experiment the calibration ran (absolute paths to the URDF and the
  CSV), for ``kincal run``/``identify``/``compensate``; when the robot or the postures were not
  a file of the user's (URDF text, a URDF with kincal's frames, arrays), the files the
  experiment ran on are written into ``inputs/`` and it names those;
- ``results.json`` (``kincal-results`` version 2, with its ``serial`` section) and the report.

:func:`write_outputs` writes them into one folder as a set (all new, or all as they were), only
into a folder that is empty or that an earlier calibration wrote, and there replaces only the
files it writes: a file of the user's in it is kept (:mod:`kincal.files.output_files`). Each
file carries kincal's marker, so that no file kincal did not write is overwritten; the input
URDF and CSV are never overwritten (calibrating ``OUT/ROBOT.urdf`` into the same ``OUT`` is refused).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kincal.compensation.calibrated_machine import URDF_MARKER, marked_urdf
from kincal.compensation.urdf_export import ExtraJoint, calibrated_urdf
from kincal.errors import ConfigError
from kincal.files.joint_csv import matrix_quaternion
from kincal.files.output_files import Output, check_replaceable_folder, write_all, write_output
from kincal.report.results import RESULTS_MARKER, SCHEMA, results_document, results_text
from kincal.serial.calibration import SerialCalibration
from kincal.serial.frames import FRAME_JOINTS, FRAMES_MARKER, INSTRUMENT_LINK, TARGET_LINK, frames_text, output_names
from kincal.serial.inputs import POSTURES_MARKER, is_temporary
from kincal.serial.offsets import OFFSETS_FILE, OFFSETS_MARKER, offsets_text


EXPERIMENT_MARKER = "# written by kincal calibrate: the experiment it ran (SI units; paths absolute)"
"""The first line of ``experiment.yaml`` (:mod:`kincal.files.output_files`)."""
NOMINAL_MARKER = "<!-- kincal calibrate: the robot it calibrated, as given (nominal; kincal's frames removed) -->"
"""The marker of ``inputs/ROBOT.urdf``."""


def pose_dict(matrix: np.ndarray) -> dict[str, Any]:
    """A 4x4 pose as ``xyz`` (m), URDF ``rpy`` (rad), ``quaternion_xyzw`` and ``matrix``."""
    from scipy.spatial.transform import Rotation

    rpy = Rotation.from_matrix(matrix[:3, :3]).as_euler("xyz")  # URDF rpy: R = Rz(y) Ry(p) Rx(r) = extrinsic xyz
    return {
        "xyz": matrix[:3, 3].tolist(), "rpy": rpy.tolist(), "quaternion_xyzw": matrix_quaternion(matrix[None, :3, :3])[0].tolist(),
        "matrix": matrix.tolist(),
    }


def serial_section(calibration: SerialCalibration) -> dict[str, Any]:
    """The ``serial`` section of ``results.json`` (docs/results-schema.md)."""
    machine = calibration.machine
    instrument, target = calibration.frames()
    registered_instrument, registered_target = calibration.registered_frames()
    entry = calibration.identification.experiment.setups[0]
    return {
        "urdf": str(calibration.urdf_path), "measurements": str(entry.postures.measurements.path),
        "root": machine.root, "tip": machine.tool, "chain": list(machine.actuated), "ignored_columns": list(calibration.ignored),
        "readings": "pose" if calibration.full_pose else "position", "identifiable": calibration.identifiable,
        "instrument_pose": pose_dict(instrument), "target_pose": pose_dict(target),
        "registration": {"instrument_pose": pose_dict(registered_instrument), "target_pose": pose_dict(registered_target)},
    }


def calibrated_urdf_text(calibration: SerialCalibration, frames: bool = False) -> str:
    """The calibrated robot URDF (the module docstring): the input's root, links and joints, errors folded in.

    ``frames=True``: with the fixed leaf links ``instrument`` (on the root, at the identified
    instrument frame ``T_IB^-1``) and ``target`` (on the tip, at ``T_TG``), so that a URDF
    library's transform from ``instrument`` to ``target`` at joint values ``q`` is the calibrated
    model's reading ``T_IB · T_BT(q) · T_TG``.
    """
    machine = calibration.machine
    extra = []
    if frames:
        instrument, target = calibration.frames()
        extra = [
            ExtraJoint(FRAME_JOINTS[INSTRUMENT_LINK], machine.root, INSTRUMENT_LINK, np.linalg.inv(instrument)),
            ExtraJoint(FRAME_JOINTS[TARGET_LINK], machine.tool, TARGET_LINK, target),
        ]
    e = calibration.identification.values()[: len(machine.parameters)]
    return calibrated_urdf(machine, e, extra_joints=extra)


def write_urdf(calibration: SerialCalibration, path: str | Path | None = None, frames: bool = False) -> str:
    """:func:`calibrated_urdf_text` with kincal's marker; written to ``path`` too (never over a file kincal did not write).

    Raises:
        ConfigError: ``path`` is a file kincal did not write.
    """
    text = marked_urdf(calibrated_urdf_text(calibration, frames))
    if path is not None:
        write_output(Path(path), text, URDF_MARKER, error=ConfigError)
    return text


def check_output_dir(out: Path) -> None:
    """Refuse an ``--out`` that exists and is neither empty nor an earlier calibration's output.

    Raises:
        ConfigError: the folder would be overwritten.
    """
    check_replaceable_folder(Path(out), is_calibration_output, error=ConfigError, option="--out", writer="kincal calibrate")


def is_calibration_output(folder: Path) -> bool:
    """Whether ``folder`` holds an earlier calibration's output: a ``results.json`` of schema :data:`SCHEMA` from ``calibrate``."""
    try:
        document = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(document, dict):
        return False
    return document.get("schema") == "kincal-serial-calibration" or (document.get("schema") == SCHEMA and document.get("command") == "calibrate")


def write_outputs(calibration: SerialCalibration, out: str | Path, document: dict | None = None) -> list[Path]:
    """Write the outputs of the module docstring into ``out``, as a set; returns the files written.

    ``document`` is the calibration's ``results.json`` document (``results_document`` with its
    ``serial`` section) when the caller has made it already (``kincal calibrate`` prints its
    headline first); None: it is made here.

    Every target is checked first (:func:`kincal.files.output_files.write_all`), then all are
    written together: a failure or Ctrl-C leaves ``out`` as it was; other files in ``out`` are kept.

    Raises:
        ConfigError: ``out`` exists and is neither empty nor an earlier calibration's output, a
            target is a file kincal did not write or lies behind a symbolic link, or a target is
            the calibration's input URDF or CSV.
    """
    from kincal.report.html import REPORT_MARKER, report_html

    out = Path(out)
    check_output_dir(out)
    name, frames_name = output_names(calibration.urdf_path.name)
    urdf_text = marked_urdf(calibrated_urdf_text(calibration))  # first: if it fails, nothing is written
    with_frames = marked_urdf(calibrated_urdf_text(calibration, frames=True))
    if document is None:
        document = results_document(calibration.identification, "calibrate", serial_section(calibration))
    experiment = dict(calibration.document)
    setups = [dict(s) for s in experiment["instruments"][0]["setups"]]
    copies: list[Output] = []
    machine_path = Path(calibration.machine.urdf_path)
    if is_temporary(machine_path):
        copies.append((out / "inputs" / machine_path.name, _nominal_text(machine_path), NOMINAL_MARKER))
        experiment["machine"] = str((out / "inputs" / machine_path.name).resolve())
    postures = Path(setups[0]["postures"])
    if is_temporary(postures):
        copies.append((out / "inputs" / postures.name, postures.read_text(encoding="utf-8"), POSTURES_MARKER))
        setups[0]["postures"] = str((out / "inputs" / postures.name).resolve())
    experiment["instruments"] = [{**experiment["instruments"][0], "setups": setups}]
    outputs: list[Output] = [
        (out / name, urdf_text, URDF_MARKER),
        (out / frames_name, with_frames, URDF_MARKER),
        (out / "frames.yaml", frames_text(calibration.frames_document()), FRAMES_MARKER),
        (out / OFFSETS_FILE, offsets_text(calibration), OFFSETS_MARKER),
        (out / "experiment.yaml", f"{EXPERIMENT_MARKER}\n" + yaml.safe_dump(experiment, sort_keys=False), EXPERIMENT_MARKER),
        (out / "results.json", results_text(document), RESULTS_MARKER),
        (out / "report.html", report_html(document), REPORT_MARKER),
        *copies,
    ]
    given = (calibration.urdf_path, postures, calibration.document["machine"], calibration.document["instruments"][0]["setups"][0]["postures"])
    inputs = {Path(p).resolve() for p in given if not is_temporary(Path(p))}
    for path, _, _ in outputs:
        if path.resolve() in inputs:
            raise ConfigError(f"would overwrite the calibration's input {path.name}; choose another --out", str(path))
    folders = (out, out / "inputs") if any(path.parent == out / "inputs" for path, _, _ in outputs) else (out,)
    return write_all(outputs, folders, error=ConfigError, root=out)


def _nominal_text(path: Path) -> str:
    head, _, rest = path.read_text(encoding="utf-8").partition("\n")
    return f"{head}\n{NOMINAL_MARKER}\n{rest}" if head.startswith("<?xml") else f"{NOMINAL_MARKER}\n{head}\n{rest}"
