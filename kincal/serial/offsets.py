"""``calibration_offsets.yaml``: a serial calibration as ROS robot_calibration's offsets to the input URDF.

`robot_calibration <https://github.com/mikeferguson/robot_calibration>`_ writes its result as a
flat YAML of ``name: value`` lines (``OptimizationOffsets::getOffsetYAML``,
``robot_calibration/src/optimization/offsets.cpp``; read back line by line by
``loadOffsetYAML``), SI units, each an offset to the URDF it calibrated:

- ``<joint>``: the joint offset, added to the joint position read (``getChainFK``:
  ``positionFromMsg(name) + offsets.get(name)``), rad (m for a prismatic joint);
- ``<joint>_x``, ``_y``, ``_z`` (m) and ``<joint>_a``, ``_b``, ``_c`` (rad): a frame offset
  ``C = Frame(R(a, b, c), (x, y, z))`` of the joint's origin, ``(a, b, c)`` the rotation's
  axis-angle vector ("axis-magnitude": axis times angle, not roll, pitch, yaw;
  ``rotation_from_axis_magnitude``), applied on the right (``updateURDF``:
  ``origin = origin * frame_offset``, the same in ``getChainFK`` since pull request #71).

So robot_calibration's model of a joint is ``T_origin · C · Motion(axis, q + offset)``. kincal's
is ``T_origin · Trans(tx, ty, tz) · Rx(rx) Ry(ry) Rz(rz) · Motion(axis, offset) · Motion(axis, q)``
(:mod:`kincal.compensation.urdf_export`), and since ``Motion(axis, offset) · Motion(axis, q) =
Motion(axis, q + offset)`` for revolute and prismatic joints, the map is exact:

    x, y, z = tx, ty, tz        (a, b, c) = rotvec(Rx(rx) Ry(ry) Rz(rz))        <joint> = offset

Every error source of ``kincal calibrate``'s model (the six origin components and the offset of
each joint on the chain: constant, none an error function) is written; pruned ones are 0, as
in ``ROBOT.urdf``. The two measurement frames (``frames.yaml``) are written as robot_calibration
writes the free frames of a set-up (a camera's mounting joint, a checkerboard's frame on the
gripper), under the names of the fixed joints of ``ROBOT_with_frames.urdf``: ``instrument_joint``
(root -> instrument, ``T_IB^-1``) and ``target_joint`` (tip -> target, ``T_TG``). The input URDF
has neither joint, so these two are absolute (offsets from the identity).

Units: SI (m, rad).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from kincal.compensation.urdf_export import constant_deviations, error_transform
from kincal.errors import ConfigError
from kincal.files.output_files import write_output
from kincal.serial.calibration import SerialCalibration
from kincal.serial.frames import FRAME_JOINTS, INSTRUMENT_LINK, TARGET_LINK, output_names

OFFSETS_FILE = "calibration_offsets.yaml"
"""The file name in ``--out``."""
OFFSETS_MARKER = "# written by kincal calibrate: ROS robot_calibration offsets to the input URDF (m, rad; docs/serial-calibration.md)"
"""The first line of ``calibration_offsets.yaml`` (:mod:`kincal.files.output_files`)."""
ORIGIN_COMPONENTS = ("tx", "ty", "tz", "rx", "ry", "rz")
FRAME_KEYS = ("x", "y", "z", "a", "b", "c")
"""robot_calibration's suffixes of a frame offset: translation (m), axis-angle vector (rad)."""


def frame_offset(matrix: np.ndarray) -> list[float]:
    """``x, y, z, a, b, c`` of a 4x4 transform: its translation and its rotation's axis-angle vector (angle <= pi).

    The inverse of robot_calibration's ``rotation_from_axis_magnitude``: ``R = exp([a b c]x)``.
    """
    from scipy.spatial.transform import Rotation

    return [*(float(v) for v in matrix[:3, 3]), *(float(v) for v in Rotation.from_matrix(matrix[:3, :3]).as_rotvec())]


def offsets_document(calibration: SerialCalibration) -> dict[str, float]:
    """The offsets of the module docstring, joint by joint from the root, then the two frames: name -> value (SI)."""
    machine = calibration.machine
    deviations = constant_deviations(machine, calibration.identification.values()[: len(machine.parameters)])
    components: dict[str, set[str]] = {}
    for term in machine.error_terms:
        components.setdefault(term.joint, set()).add(term.component)
    document: dict[str, float] = {}
    for joint in machine.joints:
        present = components.get(joint.name, set())
        deviation = deviations.get(joint.name, {})
        if "offset" in present:
            document[joint.name] = deviation.get("offset", 0.0)
        if present & set(ORIGIN_COMPONENTS):
            origin = error_transform({c: deviation.get(c, 0.0) for c in ORIGIN_COMPONENTS}, "fixed", joint.axis)
            document.update(zip((f"{joint.name}_{k}" for k in FRAME_KEYS), frame_offset(origin)))
    instrument, target = calibration.frames()
    for link, matrix in ((INSTRUMENT_LINK, np.linalg.inv(instrument)), (TARGET_LINK, target)):
        document.update(zip((f"{FRAME_JOINTS[link]}_{k}" for k in FRAME_KEYS), frame_offset(matrix)))
    return document


def offsets_text(calibration: SerialCalibration) -> str:
    """``calibration_offsets.yaml``'s text: :data:`OFFSETS_MARKER`, a header of comments, then one ``name: value`` a line.

    The floats are exact (PyYAML writes ``repr``; they read back bit for bit). No comment line has
    a number as its second word, so that robot_calibration's line reader (``param value``) skips them.
    """
    machine = calibration.machine
    robot = Path(calibration.urdf_path).name
    calibrated, with_frames = output_names(robot)
    instrument, target = FRAME_JOINTS[INSTRUMENT_LINK], FRAME_JOINTS[TARGET_LINK]
    header = [
        OFFSETS_MARKER,
        "# The format of ROS robot_calibration's calibration_<date>.yaml (mikeferguson/robot_calibration,",
        "# OptimizationOffsets::getOffsetYAML): one 'name: value' a line, units m and rad, offsets to",
        f"# the input URDF {robot} as given (without kincal's frames), NOT to the {calibrated} beside this",
        f"# file, which has them folded in already. For each joint of the chain {machine.root} -> {machine.tool}:",
        "#   <joint>            joint offset, rad (m if prismatic): the model's position is q_read + offset",
        "#   <joint>_x, _y, _z  translation of the origin's frame offset C, m",
        "#   <joint>_a, _b, _c  rotation of C as an axis-angle vector (axis * angle, rad; not roll pitch yaw)",
        "# applied as robot_calibration does: origin' = origin * C, then the joint moves by q_read + offset.",
        "# robot_calibration puts joint offsets into <calibration rising=...> tags, which the robot's driver",
        "# must apply; kincal's exact map: x y z = tx ty tz, (a, b, c) = rotvec(Rx(rx) Ry(ry) Rz(rz)).",
        "# A joint offset that kincal's pruning merged into the origin's rotation about the joint's axis",
        "# (the same motion) is in that joint's _a, _b, _c, and its <joint> is 0.",
        f"# {instrument}_*, {target}_*: the measurement frames (frames.yaml) as free frames, absolute",
        "# (from the identity): root -> instrument (the tracker) and tip -> target, the origins of the",
        f"# fixed joints of {with_frames}.",
    ]
    body = yaml.safe_dump(offsets_document(calibration), sort_keys=False, default_flow_style=False, width=10_000)
    return "\n".join(header) + "\n" + body


def write_offsets(calibration: SerialCalibration, path: str | Path | None = None) -> str:
    """:func:`offsets_text`; written to ``path`` too (whole or not at all; never over a file kincal did not write).

    Raises:
        ConfigError: ``path`` is a file kincal did not write.
    """
    text = offsets_text(calibration)
    if path is not None:
        write_output(Path(path), text, OFFSETS_MARKER, error=ConfigError)
    return text
