"""``calibration_offsets.yaml``: a serial calibration as ROS robot_calibration's offsets to the input URDF.

The truth is robot_calibration's own model, written here from its source
(mikeferguson/robot_calibration: ``src/optimization/offsets.cpp`` ``getFrame``, ``updateURDF``,
``loadOffsetYAML``; the chain model's ``getChainFK``; ``rotation_from_axis_magnitude``), not
kincal's code: each joint of the chain is ``T_origin · C · Motion(axis, q + offset)`` with
``C = Frame(quaternion(a, b, c), (x, y, z))``, on the *input* URDF read with ElementTree. Its
tool poses must be those of kincal's calibrated URDF (pinocchio) to 1e-9 m, and the measurement
frames must give the readings of ``ROBOT_with_frames.urdf`` (yourdfpy).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from test_serial_calibration import ARM, FIT, calibrated, predict, random_postures, realistic_errors, simulated

from kincal.errors import ConfigError
from kincal.model.kinematics import Kinematics
from kincal.serial.calibration import SerialOptions, load_serial
from kincal.serial.offsets import OFFSETS_FILE, OFFSETS_MARKER
from kincal.serial.outputs import write_outputs

NOISE = 15e-6


@pytest.fixture(scope="module")
def arm():
    machine = load_serial(ARM, "tool0")
    return machine, Kinematics(machine)


@pytest.fixture(scope="module", params=["full", "offsets"])
def written(request, arm, tmp_path_factory):
    """A pose calibration of the arm (full parameter set, or joint offsets only) written into ``--out``: (calibration, out)."""
    machine, _ = arm
    folder = tmp_path_factory.mktemp(request.param)
    options = SerialOptions(noise=NOISE, fit=replace(FIT, parameters=request.param))
    calibration = calibrated(folder, machine, simulated(arm, 40, 51, realistic_errors(machine, 5), noise=NOISE, full_pose=True), options)
    out = folder / "out"
    write_outputs(calibration, out)
    return calibration, out


# ------------------------------------------------------------------- robot_calibration, from its source


def read_offsets_like_robot_calibration(text: str) -> dict[str, float]:
    """``OptimizationOffsets::loadOffsetYAML``: per line ``str >> param >> value``; on success the last character of ``param`` (the ':') is dropped."""
    offsets = {}
    for line in text.splitlines():
        words = line.split()
        if len(words) >= 2:
            number = re.match(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", words[1])  # what operator>>(double&) reads
            if number:
                offsets[words[0][:-1]] = float(number.group(0))
    return offsets


def rotation_from_axis_magnitude(a: float, b: float, c: float) -> np.ndarray:
    """robot_calibration's ``rotation_from_axis_magnitude``: the quaternion ``(axis sin(m/2), cos(m/2))``, ``m = |(a, b, c)|``."""
    magnitude = math.sqrt(a * a + b * b + c * c)
    if magnitude == 0.0:
        return np.eye(3)
    x, y, z = (v / magnitude * math.sin(magnitude / 2) for v in (a, b, c))
    w = math.cos(magnitude / 2)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def frame(offsets: dict[str, float], name: str) -> np.ndarray:
    """``getFrame(name)``: ``Frame(rotation_from_axis_magnitude(_a, _b, _c), (_x, _y, _z))``; a missing key is 0."""
    out = np.eye(4)
    out[:3, :3] = rotation_from_axis_magnitude(*(offsets.get(f"{name}_{k}", 0.0) for k in "abc"))
    out[:3, 3] = [offsets.get(f"{name}_{k}", 0.0) for k in "xyz"]
    return out


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def urdf_origin(joint: ET.Element) -> np.ndarray:
    """A URDF joint's ``<origin>``: ``Trans(xyz) · Rz(yaw) Ry(pitch) Rx(roll)``."""
    origin = joint.find("origin")
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else [0.0] * 3
    roll, pitch, yaw = [float(v) for v in origin.get("rpy", "0 0 0").split()] if origin is not None else [0.0] * 3
    out = np.eye(4)
    out[:3, :3] = axis_angle(np.array([0, 0, 1.0]), yaw) @ axis_angle(np.array([0, 1.0, 0]), pitch) @ axis_angle(np.array([1.0, 0, 0]), roll)
    out[:3, 3] = xyz
    return out


def robot_calibration_fk(urdf: Path, tip: str, offsets: dict[str, float], positions: dict[str, float]) -> np.ndarray:
    """``getChainFK`` on the input URDF: for each joint from the root, ``T = T · T_origin · C · Motion(axis, q + offset)``."""
    robot = ET.parse(urdf).getroot()
    by_child = {joint.find("child").get("link"): joint for joint in robot.findall("joint")}
    chain, link = [], tip
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    pose = np.eye(4)
    for joint in reversed(chain):
        name = joint.get("name")
        pose = pose @ urdf_origin(joint) @ frame(offsets, name)
        if joint.get("type") != "fixed":
            axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])
            q = positions[name] + offsets.get(name, 0.0)
            motion = np.eye(4)
            if joint.get("type") == "prismatic":
                motion[:3, 3] = axis * q
            else:
                motion[:3, :3] = axis_angle(axis, q)
            pose = pose @ motion
    return pose


# ------------------------------------------------------------------- tests


def test_robot_calibrations_model_on_the_input_urdf_is_kincals_calibrated_urdf(arm, written):
    """The offsets applied as robot_calibration applies them to ``arm6r.urdf``: the tool poses of kincal's ``OUT/arm6r.urdf`` (pinocchio) to 1e-9 m.

    With joint offsets only the offsets are in the ``<joint>`` keys (the sign ``q + offset``
    matters); with the full set kincal's pruning merges each joint offset into the rotation about
    the same axis, so they are in the frames.
    """
    machine, _ = arm
    calibration, out = written
    offsets = yaml.safe_load((out / OFFSETS_FILE).read_text())
    joint_offsets = np.array([offsets[name] for name in machine.moving_joints])
    assert np.max(np.abs(joint_offsets)) > 1e-4 if calibration.document["fit"]["parameters"] == "offsets" else np.all(joint_offsets == 0)
    model = pin.buildModelFromUrdf(str(out / "arm6r.urdf"))
    data = model.createData()
    tool = model.getFrameId("tool0")
    with_frames = yourdfpy.URDF.load(str(out / "arm6r_with_frames.urdf"), load_meshes=False)
    q = random_postures(machine, 30, 7)
    predicted, rotations = predict(calibration, q)
    for row, values in enumerate(q):
        positions = dict(zip(machine.moving_joints, values))
        theirs = robot_calibration_fk(ARM, "tool0", offsets, positions)
        configuration = pin.neutral(model)
        for name, value in positions.items():
            configuration[model.joints[model.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(model, data, configuration)
        ours = data.oMf[tool].homogeneous
        assert np.max(np.abs(theirs[:3, 3] - ours[:3, 3])) < 1e-9
        assert np.max(np.abs(theirs[:3, :3] - ours[:3, :3])) < 1e-9
        # the measurement frames: root -> instrument, tip -> target (free frames from the identity)
        reading = np.linalg.inv(frame(offsets, "instrument_joint")) @ theirs @ frame(offsets, "target_joint")
        with_frames.update_cfg(positions)
        np.testing.assert_allclose(reading, with_frames.get_transform("target", "instrument"), atol=1e-9)
        assert np.max(np.abs(reading[:3, 3] - predicted[row])) < 1e-9
        assert np.max(np.abs(reading[:3, :3] - rotations[row])) < 1e-9


def test_the_file_is_yaml_with_the_documented_keys_and_robot_calibrations_reader_reads_it(arm, written):
    machine, _ = arm
    calibration, out = written
    text = (out / OFFSETS_FILE).read_text()
    assert text.splitlines()[0] == OFFSETS_MARKER
    header = [line for line in text.splitlines() if line.startswith("#")]
    assert "m and rad" in header[2] and "offsets to" in header[2] and "input URDF arm6r.urdf" in header[3]
    document = yaml.safe_load(text)
    frames = [*[j.name for j in machine.joints], "instrument_joint", "target_joint"]
    expected = [*machine.moving_joints, *(f"{name}_{k}" for name in frames for k in "xyzabc")]
    assert sorted(document) == sorted(expected)
    assert all(type(value) is float for value in document.values())  # exact floats, none read as a string
    assert read_offsets_like_robot_calibration(text) == document  # the comments are skipped, every line read
    assert calibration.to_offsets() == text
    # the values are the identified ones: a translation error is the frame's x, y, z
    values = {p.name: p.value for p in calibration.parameters}
    assert [document[f"wrist_1_joint_{k}"] for k in "xyz"] == [values[f"wrist_1_joint_t{k}"] for k in "xyz"]


def test_written_with_the_set_replaced_on_a_rerun_and_never_over_a_file_of_the_users(arm, written, tmp_path):
    machine, _ = arm
    calibration, out = written
    again = calibrated(tmp_path, machine, simulated(arm, 40, 52, realistic_errors(machine, 5), noise=NOISE, full_pose=True),
                       SerialOptions(noise=NOISE))
    paths = write_outputs(again, out)  # the same --out again: replaced, with the others
    assert out / OFFSETS_FILE in paths
    assert (out / OFFSETS_FILE).read_text() == again.to_offsets() != calibration.to_offsets()
    (out / OFFSETS_FILE).write_text("shoulder_pan_joint: 0.001\n")  # the user's own file of that name
    before = {path.name: path.read_bytes() for path in out.iterdir()}
    with pytest.raises(ConfigError, match=r"calibration_offsets\.yaml: refusing to overwrite a file kincal did not write"):
        write_outputs(calibration, out)
    assert {path.name: path.read_bytes() for path in out.iterdir()} == before  # nothing of the set was written
    with pytest.raises(ConfigError, match=r"calibration_offsets\.yaml: refusing to overwrite"):
        calibration.to_offsets(out / OFFSETS_FILE)
    assert calibration.to_offsets(tmp_path / "mine.yaml") == (tmp_path / "mine.yaml").read_text()
