"""Closed-form registration of an instrument watching a target on the tool, for instrument plugins.

An instrument watching a target on the tool sees ``m_i = T_IB · T_BT_i · T_TG``: ``T_IB`` the
machine's base in the instrument frame, ``T_BT_i`` the tool pose of sample ``i``, ``T_TG`` the
target in the tool frame. The instrument frame is arbitrary (a motion-capture frame metres from
the machine, turned by any angle), so both are found in closed form before the fit
(:meth:`kincal.plugin.instrument.Instrument.register`), which then estimates small errors
about them:

- Kabsch/Horn (scipy's ``Rotation.align_vectors``) between the nominal tip points ``p_i + R_i t`` and the measured points gives
  ``R_IB``; then ``(p_IB, t)`` by linear least squares (``m_i = p_IB + R_IB p_i + R_IB R_i t``);
  alternated a few times;
- for full poses ``R_TG`` is the rotation average (scipy's ``Rotation.mean``, the chordal L2 mean)
  of ``R_i^T R_IB^T R_mi``.

Units: SI (m, rad).
"""

from __future__ import annotations

import warnings

import numpy as np


def kabsch(source: np.ndarray, destination: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion ``(R, p)`` minimising ``sum |destination_i - R source_i - p|^2`` (Kabsch/Horn).

    ``p = mean(destination) - R mean(source)``; ``R`` is scipy's ``Rotation.align_vectors(a, b)``,
    which turns the centred ``b = source`` onto ``a = destination`` and is a proper rotation
    (``det R = +1``, never a reflection). Points that do not fix a rotation (fewer than three
    distinct ones, or all on a line) give one of the rotations that fit, silently: the fit then
    finds the instrument frame's remaining freedom unobservable.
    """
    from scipy.spatial.transform import Rotation

    a_mean, b_mean = source.mean(axis=0), destination.mean(axis=0)
    with warnings.catch_warnings():  # "optimal rotation is not uniquely or poorly defined": see above
        warnings.simplefilter("ignore", UserWarning)
        rotation = Rotation.align_vectors(destination - b_mean, source - a_mean)[0].as_matrix()
    return rotation, b_mean - rotation @ a_mean


def mean_rotation(rotations: np.ndarray) -> np.ndarray:
    """The chordal L2 mean of rotations (N, 3, 3): ``argmin_R sum |R - R_i|_F^2``, scipy's ``Rotation.mean``.

    It is also the rotation nearest (Frobenius) to ``sum R_i``, the projection of the sum onto SO(3).
    """
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotations).mean().as_matrix()


def register_target(
    tool_poses: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None = None, iterations: int = 30,
) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form registration of the instrument and target frames (the module docstring).

    Args:
        tool_poses: (N, 4, 4) tool poses in the machine's base (nominal kinematics).
        positions: (N, 3) measured target positions, instrument frame.
        rotations: (N, 3, 3) measured target orientations, or None.
        iterations: alternations of the rotation (Kabsch) and the linear (translation, offset) steps.

    Returns:
        ``T_IB`` (4x4, the base in the instrument frame) and ``T_TG`` (4x4, the target in the tool
        frame; identity rotation without ``rotations``).
    """
    p, r = tool_poses[:, :3, 3], tool_poses[:, :3, :3]
    count = len(p)
    offset = np.zeros(3)
    rotation, translation = np.eye(3), np.zeros(3)
    for _ in range(iterations):
        rotation, translation = kabsch(p + r @ offset, positions)
        a = np.concatenate([np.tile(np.eye(3), (count, 1, 1)), rotation @ r], axis=2).reshape(-1, 6)
        b = (positions - p @ rotation.T).reshape(-1)
        solution = np.linalg.lstsq(a, b, rcond=None)[0]
        change = np.linalg.norm(solution[3:] - offset)
        translation, offset = solution[:3], solution[3:]
        if change < 1e-12:
            break
    instrument = np.eye(4)
    instrument[:3, :3], instrument[:3, 3] = rotation, translation
    target = np.eye(4)
    target[:3, 3] = offset
    if rotations is not None:
        target[:3, :3] = mean_rotation(np.swapaxes(r, 1, 2) @ rotation.T @ rotations)
    return instrument, target
