"""Tool poses from task coordinates (``x y z`` in m, ``rx ry rz`` rotation-vector components in rad, or the tool axis ``i j k``)."""

from __future__ import annotations

import numpy as np

from kincal.model.kinematics import TASK_INDEX
from kincal.model.tool_axis import TOOL_AXIS, axis_rotations, has_tool_axis


def poses_from_task(task: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    """Homogeneous tool poses (N, 4, 4) from task-coordinate rows (N, len(task)); missing coordinates are 0.

    A tool axis ``(i, j, k)`` (normalised here) becomes the z axis of the smallest rotation from the
    base frame's (:func:`kincal.model.tool_axis.axis_rotations`): the rotation about it is free.
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    if has_tool_axis(task):
        poses = np.tile(np.eye(4), (len(values), 1, 1))
        for column, coordinate in enumerate(task):
            if coordinate in ("x", "y", "z"):
                poses[:, TASK_INDEX[coordinate], 3] = values[:, column]
        poses[:, :3, :3] = axis_rotations(values[:, [task.index(c) for c in TOOL_AXIS]])
        return poses
    full = np.zeros((len(values), 6))
    full[:, [TASK_INDEX[c] for c in task]] = values
    poses = np.tile(np.eye(4), (len(values), 1, 1))
    poses[:, :3, 3] = full[:, :3]
    if any(TASK_INDEX[c] >= 3 for c in task):  # positions only (a translational machine): identity rotations, no scipy
        from scipy.spatial.transform import Rotation  # scipy.spatial costs about 0.25 s of start-up: only rotations need it

        poses[:, :3, :3] = Rotation.from_rotvec(full[:, 3:]).as_matrix()
    return poses
