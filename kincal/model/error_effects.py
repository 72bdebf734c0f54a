"""How much each error source can move the tool: the paper's "importance" of an ES (its Fig. 5).

For error source ``j`` at its tolerance ``tol_j``, over poses ``k`` spread across the workspace:

    translation_j = max_k |EIJ_k[0:3, j]| · tol_j        (m)
    rotation_j    = max_k |EIJ_k[3:6, j]| · tol_j        (rad)

Poses are a regular grid of the workspace box for a machine that has one, else random joint
values within the joint limits (±π for unlimited revolute joints). A grid of more than
:data:`GRID_LIMIT` nodes (a 6-D workspace: 5^6 = 15625 inverse kinematics) is replaced by the
box's 2^d corners and ``count`` random poses inside it, and :func:`sampling_description` says so.
A node the machine cannot reach (a corner of a box that is not all reachable) is skipped and
counted, instead of stopping at the first one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kincal.errors import PoseError
from kincal.model.kinematics import Kinematics
from kincal.model.machine import Machine
from kincal.model.task_poses import poses_from_task


GRID_LIMIT = 1000
"""The most workspace grid nodes examined; beyond it the workspace is sampled (corners and random poses)."""


@dataclass(frozen=True)
class ErrorEffects:
    """The largest tool motion each error source causes at its tolerance.

    Attributes:
        translation: (n_e,) metres.
        rotation: (n_e,) radians.
        poses: how many poses were examined.
        sampling: how they were chosen, for a person (:func:`sampling_description`).
        skipped: how many workspace nodes were skipped as unreachable.
    """

    translation: np.ndarray
    rotation: np.ndarray
    poses: int
    sampling: str = ""
    skipped: int = 0


def sampling_description(machine: Machine, per_axis: int = 5, count: int = 200) -> str:
    """How :func:`sample_configurations` spreads its poses, in words (``kincal show`` prints it)."""
    if machine.workspace is None:
        return f"{count} poses within the joint limits (random joint values)"
    dimensions = len(machine.workspace.size)
    if per_axis**dimensions <= GRID_LIMIT:
        return f"{per_axis**dimensions} poses of the workspace (a grid of {per_axis} per coordinate)"
    return (f"{2**dimensions + count} poses of the workspace, sampled: its {2**dimensions} corners and {count} random poses "
            f"(a grid of {per_axis} per coordinate would be {per_axis**dimensions} poses)")


def sample_configurations(kinematics: Kinematics, per_axis: int = 5, count: int = 200, seed: int = 0) -> np.ndarray:
    """Configurations spread over the machine's range (see the module docstring), unreachable nodes left out."""
    return reachable_configurations(kinematics, per_axis, count, seed)[0]


def reachable_configurations(kinematics: Kinematics, per_axis: int = 5, count: int = 200, seed: int = 0) -> tuple[np.ndarray, int]:
    """:func:`sample_configurations` and how many workspace nodes it skipped as unreachable (each solved alone once the batch fails).

    Raises:
        PoseError: no node of the workspace is reachable (the first node's error).
    """
    machine = kinematics.machine
    rng = np.random.default_rng(seed)
    if machine.workspace is not None:
        low = machine.workspace.center - machine.workspace.size / 2
        high = machine.workspace.center + machine.workspace.size / 2
        if per_axis ** len(low) <= GRID_LIMIT:
            nodes = _grid([np.linspace(lo, hi, per_axis) for lo, hi in zip(low, high)])
        else:  # the corners, then random poses inside the box
            corners = _grid([np.array([lo, hi]) for lo, hi in zip(low, high)])
            nodes = np.concatenate([corners, low + (high - low) * rng.random((count, len(low)))])
        poses = poses_from_task(machine.task, nodes)
        try:
            return kinematics.solve_inverse(poses), 0
        except PoseError:
            pass
        solved, first = [], None
        for pose in poses:
            try:
                solved.append(kinematics.solve_inverse(pose[None])[0])
            except PoseError as exc:
                first = first or exc
        if not solved:
            raise first
        return np.array(solved), len(poses) - len(solved)
    ranges = []
    for name in machine.moving_joints:
        limits = machine.joint(name).limits
        ranges.append(limits if limits is not None else (-np.pi, np.pi))
    low, high = np.array(ranges).T
    return low + (high - low) * rng.random((count, len(ranges))), 0


def _grid(axes: list[np.ndarray]) -> np.ndarray:
    """Every combination of the axes' values, one row per node (the last axis varying fastest)."""
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))


def error_effects(kinematics: Kinematics, configurations: np.ndarray | None = None) -> ErrorEffects:
    """The effect of every error source at its tolerance, over ``configurations`` (default: :func:`sample_configurations`)."""
    q, skipped = reachable_configurations(kinematics) if configurations is None else (configurations, 0)
    eij = kinematics.eij(q)
    tolerances = np.array([p.tolerance for p in kinematics.machine.parameters])
    translation = np.linalg.norm(eij[:, :3, :], axis=1).max(axis=0) * tolerances
    rotation = np.linalg.norm(eij[:, 3:, :], axis=1).max(axis=0) * tolerances
    sampling = sampling_description(kinematics.machine) if configurations is None else f"{len(q)} given poses"
    if skipped:
        sampling = (f"{len(q)} reachable of {sampling} ({skipped} unreachable, skipped: the workspace box is larger than the machine "
                    "reaches there)")
    return ErrorEffects(translation, rotation, len(q), sampling, skipped)
