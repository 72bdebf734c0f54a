"""The tool-axis task coordinates ``i j k`` of a five-axis machine (the CAM / CL-data convention).

A five-axis machine commands the tool position ``x y z`` and the unit direction of the tool axis
``(i, j, k)``, both in the workpiece (base) frame; the rotation about the tool axis is free (the
spindle turns about it anyway). The tool axis is the tool frame's z axis, ``a = R e_z``.

A target pose ``(R_t, p_t)`` carries its axis as the z column of ``R_t``; its x and y columns
``u, v`` are any two unit vectors completing it (:func:`axis_rotations` gives the smallest
rotation that takes ``e_z`` to the axis). The inverse kinematics imposes the two equations

    2 u · a(q) / (1 + a_t · a(q)) = 0,    2 v · a(q) / (1 + a_t · a(q)) = 0

the stereographic coordinates of ``a`` seen from ``-a_t``, zero at ``a = a_t`` only (``u · a = v · a = 0``
alone holds at ``-a_t`` too) and equal to ``u · a, v · a`` to first order there: two equations for
the two degrees of freedom of a direction, so that ``x y z i j k`` are five commands for five axes.

**The machine's own singularity (the pole).** Where the target axis is parallel to a rotary axis
of the machine (a table-table A/C machine at A = 0: the C axis is the tool axis) that rotary axis
only turns the tool about itself and the task does not determine it; near there it is determined
but ill-conditioned (a tool axis 20 µrad from the pole fixes C, which a 20 µrad change of the
target turns by up to 180 deg). As an NC's pole handling does (Siemens' pole limit), a rotary
axis within :data:`POLE_ANGLE` of the target tool axis is held at its previous command (the
start of the solve: the previous pose of a path), so that a path through the pole keeps C
continuous; the other axes put the tool point on the target exactly and the tool axis as near as
they can: within ``2 · POLE_ANGLE`` of it, and exactly on it at the pole itself. A compensated
NC's pole moves with the rotary axes' tilts (tens of µrad): the pole angle is well above them.
"""

from __future__ import annotations

import numpy as np

from kincal.errors import ConfigError

TOOL_AXIS = ("i", "j", "k")
"""The tool-axis task coordinates: the unit tool axis (tool frame z) in the base frame."""
POLE_ANGLE = 2e-4
"""A rotary axis within this angle (rad, 41 arcsec) of the target tool axis is held at its previous command (the pole)."""


def has_tool_axis(task: tuple[str, ...]) -> bool:
    """Whether the task coordinates are a tool axis ``i j k`` (rather than rotation-vector components)."""
    return any(c in TOOL_AXIS for c in task)


def commands(task: tuple[str, ...]) -> int:
    """The number of commands the task coordinates fix: ``i j k`` are one direction, two."""
    return len(task) - 1 if has_tool_axis(task) else len(task)


def axis_rotations(axes: np.ndarray) -> np.ndarray:
    """The smallest rotations (N, 3, 3) that take ``e_z`` to the unit ``axes`` (N, 3) (normalised here).

    ``R = I + [w]x + [w]x^2 / (1 + c)`` with ``w = e_z × a``, ``c = e_z · a`` (Rodrigues with the
    angle's sine and cosine); for ``a = -e_z`` the half turn about x.

    Raises:
        ConfigError: an axis of zero length (or not finite).
    """
    a = np.atleast_2d(np.asarray(axes, dtype=float))
    norm = np.linalg.norm(a, axis=1)
    if np.any(norm == 0.0) or not np.all(np.isfinite(norm)):
        first = int(np.argmax(~(norm > 0.0) | ~np.isfinite(norm)))
        raise ConfigError(f"sample {first}: a tool axis (i, j, k) = {tuple(float(v) for v in a[first])} has no direction; expected a vector of non-zero length")
    a = a / norm[:, None]
    w = np.column_stack([-a[:, 1], a[:, 0], np.zeros(len(a))])  # e_z × a
    c = a[:, 2]
    k = np.zeros((len(a), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 0], k[:, 1, 2], k[:, 2, 0], k[:, 2, 1] = -w[:, 2], w[:, 1], w[:, 2], -w[:, 0], -w[:, 1], w[:, 0]
    reversed_ = c < -1.0 + 1e-12
    factor = np.where(reversed_, 0.0, 1.0 / np.where(reversed_, 1.0, 1.0 + c))
    rotations = np.eye(3) + k + (k @ k) * factor[:, None, None]
    rotations[reversed_] = np.diag([1.0, -1.0, -1.0])
    return rotations


def rays_meet_box(axes: np.ndarray, low: np.ndarray, high: np.ndarray, slack: float = 1e-9) -> np.ndarray:
    """Whether each ray ``t · a``, ``t > 0``, of the axes (N, 3) meets the box ``low .. high`` (3,): the workspace's test of ``i j k``.

    A box on the axis components holds directions, not points: an axis is inside when some positive
    multiple of it is (slab method: the intervals of ``t`` allowed by each component intersect at a
    ``t > 0``). Components of the unit axis within ``slack`` of 0 count as 0 (a horizontal axis
    computed as ``k = -1e-17`` is horizontal).
    """
    a = np.atleast_2d(np.asarray(axes, dtype=float))
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    a = np.where(np.abs(a) <= slack, 0.0, a)
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    zero = a == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        first, second = low / np.where(zero, 1.0, a), high / np.where(zero, 1.0, a)
    spans = (low <= 0.0) & (0.0 <= high)  # a zero component is in its slab for every t when the slab holds 0
    start = np.where(zero, np.where(spans, -np.inf, np.inf), np.minimum(first, second))
    end = np.where(zero, np.where(spans, np.inf, -np.inf), np.maximum(first, second))
    begin, finish = np.max(start, axis=1), np.min(end, axis=1)
    return (finish >= begin) & (finish > 0.0)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angle (N,) between unit vectors ``a`` and ``b`` (N, 3), rad: ``atan2(|a × b|, a · b)``."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("ni,ni->n", a, b))
