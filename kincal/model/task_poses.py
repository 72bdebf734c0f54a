"""Tool poses from task coordinates (``x y z`` in m, ``rx ry rz`` rotation-vector components in rad)."""

from __future__ import annotations

import numpy as np

from kincal.model.kinematics import TASK_INDEX


def poses_from_task(task: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    """Homogeneous tool poses (N, 4, 4) from task-coordinate rows (N, len(task)); missing coordinates are 0."""
    from scipy.spatial.transform import Rotation  # scipy.spatial costs about 0.25 s of start-up: only task-space input needs it

    values = np.atleast_2d(np.asarray(values, dtype=float))
    full = np.zeros((len(values), 6))
    full[:, [TASK_INDEX[c] for c in task]] = values
    poses = np.tile(np.eye(4), (len(values), 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(full[:, 3:]).as_matrix()
    poses[:, :3, 3] = full[:, :3]
    return poses
