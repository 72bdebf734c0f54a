"""kincal's URDF reader (``kincal.model.machine.read_urdf``, the standard library's XML parser)
against yourdfpy's reading of the same files: every joint's type, links, origin, axis and limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from kincal.model.machine import read_urdf
from conftest import DATASETS, MACHINES, needs_datasets



def assert_reads_as_yourdfpy(path: Path) -> None:
    root, joints = read_urdf(path)
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert root == robot.base_link
    assert list(joints) == [joint.name for joint in robot.robot.joints]
    for raw in robot.robot.joints:
        joint = joints[raw.name]
        assert joint.type == ("revolute" if raw.type == "continuous" else raw.type)
        assert (joint.parent, joint.child) == (raw.parent, raw.child)
        np.testing.assert_allclose(joint.origin, np.eye(4) if raw.origin is None else raw.origin, rtol=0, atol=1e-15)
        axis = np.array([1.0, 0.0, 0.0]) if raw.axis is None else np.asarray(raw.axis, dtype=float)
        np.testing.assert_allclose(joint.axis, axis / (np.linalg.norm(axis) or 1.0), rtol=0, atol=1e-15)  # a fixed joint may say "0 0 0"
        limit = raw.limit
        bounded = raw.type != "continuous" and limit is not None and limit.lower is not None and limit.upper is not None and limit.upper > limit.lower
        assert joint.limits == ((limit.lower, limit.upper) if bounded else None)


@pytest.mark.parametrize("path", sorted(MACHINES.rglob("*.urdf")), ids=lambda path: path.name)
def test_every_bundled_urdf_reads_as_yourdfpy_reads_it(path):
    assert_reads_as_yourdfpy(path)


@needs_datasets
def test_the_tiago_urdf_reads_as_yourdfpy_reads_it():
    assert_reads_as_yourdfpy(DATASETS / "tiago-mocap" / "tiago.urdf")


def test_a_rotated_origin_is_urdfs_fixed_axis_roll_pitch_yaw(tmp_path):
    """``rpy="r p y"`` is ``Rz(y) Ry(p) Rx(r)`` (URDF's fixed axes), written out by hand."""
    r, p, y = 0.3, -0.7, 1.9
    path = tmp_path / "one.urdf"
    path.write_text(
        '<robot name="one"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        f'<parent link="a"/><child link="b"/><origin xyz="0.1 -0.2 0.3" rpy="{r} {p} {y}"/><axis xyz="0 0 2"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>', encoding="utf-8")
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    joint = read_urdf(path)[1]["j"]
    np.testing.assert_allclose(joint.origin[:3, :3], rz @ ry @ rx, atol=1e-15)
    np.testing.assert_allclose(joint.origin[:3, 3], [0.1, -0.2, 0.3])
    np.testing.assert_allclose(joint.axis, [0, 0, 1])
    assert joint.limits == (-1.0, 1.0)
    assert_reads_as_yourdfpy(path)
