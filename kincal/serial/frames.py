"""The instrument and target frames of a serial calibration, kept apart from the robot's URDF.

``kincal calibrate`` writes the calibrated robot URDF with the input's root, links and joints
(drop-in: loadable wherever the original was) and the two measurement frames beside it:

- ``frames.yaml`` (:func:`frames_text`, read back by :func:`read_frames`), schema
  ``kincal_frames: 1``::

      kincal_frames: 1
      robot: arm6r.urdf                # the calibrated robot URDF beside this file
      readings: position               # or pose
      frames:
        instrument:                    # the instrument's (tracker's, mocap's) frame
          parent: base_link            # the robot's root link
          translation: [x, y, z]       # m: the frame's origin in the parent frame
          quaternion_xyzw: [qx, qy, qz, qw]   # its orientation in the parent (unit, w >= 0)
          rpy: [roll, pitch, yaw]      # rad, the same orientation as a URDF origin: Rz(yaw) Ry(pitch) Rx(roll)
        target:                        # the target (reflector, marker, probe) on the tool
          parent: tool0                # the calibrated tip link
          translation: [x, y, z]
          quaternion_xyzw: [qx, qy, qz, qw]   # identity for position readings (not observed)
          rpy: [roll, pitch, yaw]

  With ``T_parent_frame`` the 4x4 transform of a frame's entry and ``T_root_tip(q)`` the
  calibrated URDF's forward kinematics, the predicted reading at joint values ``q`` is the
  target in the instrument frame::

      T_instrument_target(q) = T_root_instrument^-1 · T_root_tip(q) · T_tip_target

  (the position is its translation). These are ROS ``static_transform_publisher`` frames:
  ``x y z qx qy qz qw parent child``.
- ``ROBOT_with_frames.urdf``: the calibrated robot plus two fixed leaf links, ``instrument``
  on the root (joint ``instrument_joint``) and ``target`` on the tip (``target_joint``), so that
  any URDF library's transform from ``instrument`` to ``target`` is the reading.

A URDF that carries kincal's frames (that second file, or the calibrated URDF of kincal before
0.2, whose root was ``instrument``) can be calibrated again: :func:`strip_frames` removes them
and they are re-estimated. A link named ``instrument`` or ``target`` that is not kincal's frame
(a fixed joint of that name to a leaf, or from the root) is refused, since the frames would
clash with it.

Units: SI (m, rad).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kincal.errors import ConfigError, MachineDefinitionError

INSTRUMENT_LINK = "instrument"
TARGET_LINK = "target"
FRAME_JOINTS = {INSTRUMENT_LINK: f"{INSTRUMENT_LINK}_joint", TARGET_LINK: f"{TARGET_LINK}_joint"}
"""kincal's frame links and the fixed joints that attach them."""
FRAMES_MARKER = "# written by kincal calibrate: the instrument and target frames of the calibrated robot (m, rad; docs/serial-calibration.md)"
"""The first line of ``frames.yaml`` (:mod:`kincal.files.output_files`)."""
FRAMES_VERSION = 1
WITH_FRAMES = "_with_frames"


def output_names(urdf_name: str) -> tuple[str, str]:
    """The calibrated robot's and the with-frames URDF's file names: ``ROBOT.urdf``, ``ROBOT_with_frames.urdf``.

    ``ROBOT`` is the input's name without ``_with_frames`` (recalibrating that file writes ``ROBOT.urdf`` again).
    """
    stem = Path(urdf_name).stem.removesuffix(WITH_FRAMES) or Path(urdf_name).stem
    return f"{stem}.urdf", f"{stem}{WITH_FRAMES}.urdf"


def _joints_touching(robot: ET.Element, link: str) -> list[ET.Element]:
    return [j for j in robot.findall("joint") if link in (_end(j, "parent"), _end(j, "child"))]


def _end(joint: ET.Element, which: str) -> str | None:
    element = joint.find(which)
    return None if element is None else element.get("link")


def strip_frames(text: str, where: str) -> tuple[str, tuple[str, ...]]:
    """A URDF text without kincal's frame links and joints (the module docstring), and the frames removed.

    kincal's frame is a link ``instrument`` or ``target`` with exactly one joint, the fixed
    ``instrument_joint`` / ``target_joint``: ``target`` its child (a leaf); ``instrument`` its
    child (a leaf on the root) or its parent (the root, kincal before 0.2).

    Raises:
        MachineDefinitionError: not XML, or a link ``instrument``/``target`` that is not kincal's frame.
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise MachineDefinitionError(f"not a readable URDF: not XML ({exc})", where) from exc
    links = {link.get("name"): link for link in robot.findall("link")}
    removed = []
    for name, joint_name in FRAME_JOINTS.items():
        if name not in links:
            continue
        joints = _joints_touching(robot, name)
        ours = (
            len(joints) == 1 and joints[0].get("name") == joint_name and joints[0].get("type") == "fixed"
            and (_end(joints[0], "child") == name or (name == INSTRUMENT_LINK and _end(joints[0], "parent") == name))
        )
        if not ours:
            raise MachineDefinitionError(
                f"the URDF has a link '{name}' that is not kincal's {name} frame (a link attached only by the fixed joint '{joint_name}'); "
                f"kincal names its frames '{INSTRUMENT_LINK}' and '{TARGET_LINK}': rename that link", where,
            )
        robot.remove(joints[0])
        robot.remove(links[name])
        removed.append(name)
    if not removed:
        return text, ()
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode", xml_declaration=True) + "\n", tuple(removed)


def pose_entry(parent: str, matrix: np.ndarray) -> dict[str, Any]:
    """One frame of ``frames.yaml``: ``parent``, ``translation`` (m), ``quaternion_xyzw``, ``rpy`` (rad)."""
    from scipy.spatial.transform import Rotation

    rotation = Rotation.from_matrix(matrix[:3, :3])
    quaternion = rotation.as_quat()
    if quaternion[3] < 0.0:
        quaternion = -quaternion
    return {
        "parent": parent, "translation": [float(v) for v in matrix[:3, 3]], "quaternion_xyzw": [float(v) for v in quaternion],
        "rpy": [float(v) for v in rotation.as_euler("xyz")],  # URDF rpy: R = Rz(y) Ry(p) Rx(r) = extrinsic xyz
    }


def frames_document(robot_file: str, root: str, tip: str, base_in_instrument: np.ndarray, target_in_tip: np.ndarray,
                    full_pose: bool) -> dict[str, Any]:
    """The ``frames.yaml`` document (the module docstring) of the identified ``T_IB`` (the root in the instrument frame) and ``T_TG``."""
    return {
        "kincal_frames": FRAMES_VERSION, "robot": robot_file, "readings": "pose" if full_pose else "position",
        "frames": {INSTRUMENT_LINK: pose_entry(root, np.linalg.inv(base_in_instrument)), TARGET_LINK: pose_entry(tip, target_in_tip)},
    }


def frames_text(document: dict[str, Any]) -> str:
    """``frames.yaml``'s text: :data:`FRAMES_MARKER`, then the document (floats exact: they read back bit for bit)."""
    return f"{FRAMES_MARKER}\n" + yaml.safe_dump(document, sort_keys=False, default_flow_style=None)


def read_frames(path: str | Path) -> dict[str, tuple[str, np.ndarray]]:
    """The frames of a ``frames.yaml``: name -> (parent link, 4x4 ``T_parent_frame``), from the translation and quaternion.

    Raises:
        ConfigError: not a kincal frames file, or a frame lacks a key (named as ``file: key``).
    """
    from scipy.spatial.transform import Rotation

    from kincal.files.yaml_block import BlockReader
    from kincal.files.yaml_file import load_yaml

    path = Path(path)
    top = BlockReader(load_yaml(path), str(path), ("kincal_frames", "robot", "readings", "frames"))
    top.version("kincal_frames")
    frames = top.mapping("frames", None)
    out: dict[str, tuple[str, np.ndarray]] = {}
    for name in frames.block:
        entry = frames.mapping(str(name), ("parent", "translation", "quaternion_xyzw", "rpy"))
        translation, quaternion = entry.get("translation", None), entry.get("quaternion_xyzw", None)
        try:
            matrix = np.eye(4)
            matrix[:3, 3] = np.asarray(translation, dtype=float).reshape(3)
            matrix[:3, :3] = Rotation.from_quat(np.asarray(quaternion, dtype=float).reshape(4)).as_matrix()
        except (TypeError, ValueError) as exc:
            raise ConfigError("expected translation: [x, y, z] (m) and quaternion_xyzw: [qx, qy, qz, qw]", entry.where) from exc
        out[str(name)] = (entry.name("parent"), matrix)
    return out
