"""Calibrating a serial robot from its URDF and instrument readings of a target on its tool.

The measurement equation of posture ``i`` (joint values ``q_i``) is

    m_i = T_IB · T_BT(q_i, e) · T_TG

- ``T_IB`` the robot base (the URDF root) in the instrument's frame: **the instrument pose**,
  6 unknowns;
- ``T_BT(q, e)`` the tool (tip link) in the base: the robot's kinematics with its geometric
  errors ``e`` (:class:`kincal.kinematics.Kinematics`; by default 6 components of every
  joint origin and the offset of every moving joint, deliberately redundant);
- ``T_TG`` the target in the tip frame: **the target offset**, 3 unknowns for a position
  reading (``m`` is the target's origin), 6 for a full pose.

The two frames are parametrised by small errors about a nominal value, as joint origins are:
``T_IB = T_IB0 · Trans(x, y, z) · Rx(rx) Ry(ry) Rz(rz)`` and the same for ``T_TG``. The
nominal ``T_IB0, T_TG0`` come from a closed-form registration, because the instrument frame is
arbitrary (a motion-capture frame metres from the robot, turned by any angle) and linearising
about the identity would fail:

1. Kabsch/Horn between the nominal tip points ``p_i + R_i t`` and the measured points gives
   ``R_IB``; then ``(p_IB, t)`` by linear least squares (``m_i = p_IB + R_IB p_i + R_IB R_i t``);
   alternated a few times; for full poses ``R_TG`` is the rotation average of
   ``R_i^T R_IB^T R_mi``.
2. Levenberg-Marquardt on the two frames alone with the nominal robot: **registration only**,
   the "before" model of every comparison. The frames' nominal values are reset to its result.
3. ``M = d m / d(frames, e)`` at that point (the robot columns are ``d m / d twist · EIJ``, the
   frame columns by automatic differentiation), weighted by the noise; pruning
   (:func:`kincal.pruning.prune` on the tolerance-scaled ``M``, the frames kept first) chooses
   an identifiable subset of the robot's parameters. For well-spread postures its size is the
   theoretical count ``4R + 2P + 6`` (full poses) or ``4R + 2P + 3`` (positions), frames
   included, ``R`` and ``P`` the revolute and prismatic joints of the chain.
4. Levenberg-Marquardt on the kept parameters, exact Jacobian (:func:`refine_nonlinear`); the
   covariance is ``s^2 (J^T J)^-1`` with ``s^2`` the weighted residual variance.

With a robust loss (Huber, soft-L1, Cauchy) step 4 is first solved with that loss (scipy's
trust-region solver) and a scale ``σ̂ = 1.4826 · MAD`` of the weighted residuals; a posture
whose squared residual ``|r_i / σ̂|^2`` exceeds the chi-square quantile of the two-sided
``k``-sigma probability (``k = 3`` by default; ``r_i`` has 3 or 6 components) is rejected, and
step 4 is solved again, least squares, on the others.

Units: SI (m, rad) everywhere.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from scipy.optimize import least_squares
from scipy.stats import chi2, norm

import kincal
from kincal.atomic import write_text_atomic
from kincal.batch import BatchFunction, dense_function
from kincal.errors import ConfigError, IdentifiabilityError, KincalError, MachineDefinitionError, MeasurementFileError, SolverError
from kincal.joint_csv import JointMeasurements, matrix_quaternion, read_joint_csv, unit_factor
from kincal.kinematics import Kinematics
from kincal.least_squares import Estimate, refine_nonlinear
from kincal.machine_description import Machine, load_machine
from kincal.parameters import Parameter
from kincal.pruning import PruningResult, prune
from kincal.spatial import rot_x, rot_y, rot_z, rotation_error, vee_antisymmetric
from kincal.urdf_export import ExtraJoint, calibrated_urdf

SUBSETS = ("full", "offsets", "none")
"""Robot parameters a calibration may estimate: all (pruned), the joint offsets only, none."""
SUBSET_LABELS = {"none": "registration only", "offsets": "joint offsets", "full": "full geometry"}
LOSSES = ("linear", "huber", "soft_l1", "cauchy")
SELECTIONS = ("none", "cv")
SELECT_GRID = (1e-3, 1e-2, 3e-2, 0.05, 0.1, 0.15)
"""Correlation tolerances ``--select cv`` chooses from (the default 1e-3 keeps the full identifiable set)."""
SELECT_FOLDS = 5
DEFAULT_NOISE = 0.2e-3
"""1-sigma noise per coordinate of a position reading, m: a motion-capture marker (the TIAGo
data set's README). A laser tracker is about ten times better: pass ``noise=20e-6`` or less."""
DEFAULT_LEVER = 0.1
"""The default angular noise is ``noise / DEFAULT_LEVER`` rad: a rigid body of markers 0.1 m across."""
FRAME_COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
FRAME_TOLERANCE = {"length": 1e-3, "angle": 1e-3}
"""Tolerances of the frame errors about the registration: what it leaves, 1 mm and 1 mrad."""
ROBUST_ROUNDS = 5
"""Robust solves, each with the scale of the previous one's residuals."""
INSTRUMENT_LINK = "instrument"
TARGET_LINK = "target"
SCHEMA = "kincal-serial-calibration"
SCHEMA_VERSION = 1


# ----------------------------------------------------------------------------------- options


@dataclass(frozen=True)
class CalibrationOptions:
    """How to calibrate.

    Attributes:
        parameters: ``full`` (every robot parameter, pruned to an identifiable set),
            ``offsets`` (the joint offsets only) or ``none`` (registration only).
        noise: 1-sigma noise of each position coordinate, m.
        angle_noise: 1-sigma noise of each orientation component, rad (full poses); default
            ``noise / 0.1 m``.
        loss: ``linear`` (least squares) or a robust loss: ``huber``, ``soft_l1``, ``cauchy``.
        outlier_k: with a robust loss, reject postures beyond this many sigma (see the module
            docstring).
        observability_ratio: pruning's step 1 threshold (on the tolerance-scaled ``M``).
        correlation_tolerance: pruning's step 2 threshold.
        max_iterations: the most model evaluations of each Levenberg-Marquardt solve.
        select: ``none``, or ``cv``: choose ``correlation_tolerance`` among
            :data:`SELECT_GRID` by 5-fold cross-validation on the training data (fewer,
            better-determined parameters when the postures are few for the model).
    """

    parameters: str = "full"
    noise: float = DEFAULT_NOISE
    angle_noise: float | None = None
    loss: str = "linear"
    outlier_k: float = 3.0
    observability_ratio: float = 0.01
    correlation_tolerance: float = 1e-3
    max_iterations: int = 100
    select: str = "none"

    def __post_init__(self) -> None:
        if self.parameters not in SUBSETS:
            raise ConfigError(f"unknown parameter set '{self.parameters}'; accepted: {', '.join(SUBSETS)}")
        if self.loss not in LOSSES:
            raise ConfigError(f"unknown loss '{self.loss}'; accepted: {', '.join(LOSSES)}")
        if not (self.noise > 0.0 and math.isfinite(self.noise)):
            raise ConfigError(f"the noise must be a positive length, got {self.noise!r} m")
        if self.angle_noise is not None and not (self.angle_noise > 0.0 and math.isfinite(self.angle_noise)):
            raise ConfigError(f"the angular noise must be a positive angle, got {self.angle_noise!r} rad")
        if self.select not in SELECTIONS:
            raise ConfigError(f"unknown selection '{self.select}'; accepted: {', '.join(SELECTIONS)}")
        if not self.outlier_k > 0.0:
            raise ConfigError(f"the outlier threshold k must be positive, got {self.outlier_k!r}")

    @property
    def rotation_noise(self) -> float:
        """The angular noise, rad."""
        return self.angle_noise if self.angle_noise is not None else self.noise / DEFAULT_LEVER

    def with_parameters(self, parameters: str) -> CalibrationOptions:
        """The same options with another parameter set."""
        return replace(self, parameters=parameters)


# ----------------------------------------------------------------------------------- frames


def small_transform(delta: np.ndarray) -> np.ndarray:
    """``Trans(d[0:3]) · Rx(d[3]) Ry(d[4]) Rz(d[5])`` as a 4x4 matrix (the ES convention)."""
    a, b, c = delta[3:6]
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    out = np.eye(4)
    out[:3, :3] = rx @ ry @ rz
    out[:3, 3] = delta[:3]
    return out


@dataclass(frozen=True)
class Frames:
    """The nominal measurement frames a fit linearises about.

    Attributes:
        instrument: 4x4 pose of the robot base (URDF root) in the instrument frame, ``T_IB0``.
        target: 4x4 pose of the target in the tip link, ``T_TG0`` (identity rotation for
            position readings).
    """

    instrument: np.ndarray
    target: np.ndarray

    def applied(self, frame_errors: np.ndarray, full_pose: bool) -> Frames:
        """The frames with errors ``[instrument (6), target (3 or 6)]`` folded in."""
        target = np.zeros(6)
        target[: 6 if full_pose else 3] = frame_errors[6:]
        return Frames(self.instrument @ small_transform(frame_errors[:6]), self.target @ small_transform(target))


def kabsch(source: np.ndarray, destination: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion ``(R, p)`` minimising ``sum |destination_i - R source_i - p|^2`` (Kabsch/Horn)."""
    a_mean, b_mean = source.mean(axis=0), destination.mean(axis=0)
    h = (source - a_mean).T @ (destination - b_mean)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rotation, b_mean - rotation @ a_mean


def project_rotation(matrix: np.ndarray) -> np.ndarray:
    """The rotation nearest to a 3x3 matrix (Frobenius norm)."""
    u, _, vt = np.linalg.svd(matrix)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0]) @ vt


def register(tool_poses: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None = None, iterations: int = 30) -> Frames:
    """Closed-form registration of the instrument and target frames (step 1 of the module docstring).

    Args:
        tool_poses: (N, 4, 4) tip poses in the robot base (nominal kinematics).
        positions: (N, 3) measured target positions, instrument frame.
        rotations: (N, 3, 3) measured target orientations, or None.
        iterations: alternations of the rotation (Kabsch) and the linear (translation, offset) steps.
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
        target[:3, :3] = project_rotation(np.sum(np.swapaxes(r, 1, 2) @ rotation.T @ rotations, axis=0))
    return Frames(instrument, target)


def _frame_function(full_pose: bool) -> ca.Function:
    """``(tool p, tool R, frame errors, nominal frames, measured) -> (residual, d model / d(twist, frames))``.

    The residual is ``observed - model``: the position, then (full poses) ``vee(R_meas R_model^T)``,
    the small rotation from the model to the measured orientation, instrument frame.
    """
    p = ca.SX.sym("position", 3)
    r = ca.SX.sym("rotation", 3, 3)
    n_target = 6 if full_pose else 3
    errors = ca.SX.sym("frame_errors", 6 + n_target)
    base_r, base_p = ca.SX.sym("instrument_rotation", 3, 3), ca.SX.sym("instrument_position", 3)
    target_r, target_p = ca.SX.sym("target_rotation", 3, 3), ca.SX.sym("target_position", 3)
    measured_p, measured_r = ca.SX.sym("measured_position", 3), ca.SX.sym("measured_rotation", 3, 3)
    twist = ca.SX.sym("twist", 6)
    w = twist[3:]
    skew = ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))
    tool_p, tool_r = p + twist[:3], (ca.SX.eye(3) + skew) @ r
    b = errors[:6]
    instrument_r = base_r @ rot_x(b[3]) @ rot_y(b[4]) @ rot_z(b[5])
    instrument_p = base_p + base_r @ b[:3]
    t = errors[6:]
    offset = target_p + target_r @ t[:3]
    model_p = instrument_p + instrument_r @ (tool_p + tool_r @ offset)
    parts = [measured_p - model_p]
    if full_pose:
        model_r = instrument_r @ tool_r @ target_r @ rot_x(t[3]) @ rot_y(t[4]) @ rot_z(t[5])
        parts.append(vee_antisymmetric(measured_r @ model_r.T))
    residual = ca.vertcat(*parts)
    zero = ca.DM.zeros(6)
    value = ca.substitute(residual, twist, zero)
    d_twist = -ca.substitute(ca.jacobian(residual, twist), twist, zero)
    d_frames = -ca.jacobian(value, errors)
    return dense_function(
        "serial_frames", [p, r, errors, base_r, base_p, target_r, target_p, measured_p, measured_r],
        [value, d_twist, d_frames],
        ["position", "rotation", "frame_errors", "instrument_rotation", "instrument_position", "target_rotation",
         "target_position", "measured_position", "measured_rotation"],
        ["residual", "d_twist", "d_frames"],
    )


# ----------------------------------------------------------------------------------- the model


def frame_parameters(full_pose: bool) -> list[Parameter]:
    """The instrument's and the target's unknowns (errors about the registration), preferred."""
    out = []
    for source, components in (("instrument", FRAME_COMPONENTS), ("target", FRAME_COMPONENTS if full_pose else FRAME_COMPONENTS[:3])):
        for component in components:
            kind = "angle" if component.startswith("r") else "length"
            what = "robot base in the instrument frame" if source == "instrument" else "target in the tip frame"
            out.append(Parameter(
                f"{source}_{component}", len(out) + 1, kind, FRAME_TOLERANCE[kind], source=source, preferred=True,
                meaning=f"{component} error of the {what}, about the registration",
            ))
    return out


class SerialModel:
    """The readings of an instrument watching a target on a serial robot's tip.

    The parameter vector is ``x = [instrument (6), target (3 or 6), robot e (n_e)]``.

    Args:
        machine: the robot (a serial machine, as :func:`kincal.machine_description.load_machine`
            builds from a bare URDF).
        full_pose: the readings are full poses (else target positions).
    """

    def __init__(self, machine: Machine, full_pose: bool, kinematics: Kinematics | None = None) -> None:
        if machine.loops:
            raise MachineDefinitionError("serial calibration needs a serial chain; this machine has loop closures", str(machine.source))
        self.machine = machine
        self.kinematics = kinematics or Kinematics(machine)
        self.full_pose = full_pose
        self.reading_size = 6 if full_pose else 3
        frames = frame_parameters(full_pose)
        self.n_frame = len(frames)
        start = len(frames)
        robot = [
            Parameter(p.name, p.index, p.kind, p.tolerance, p.source, p.preferred, p.nc, p.meaning) for p in machine.parameters
        ]
        self.parameters: list[Parameter] = frames + robot
        self.robot_slice = slice(start, start + len(robot))
        self._frames = BatchFunction(_frame_function(full_pose))

    @cached_property
    def joint_counts(self) -> tuple[int, int]:
        """``(R, P)``: the revolute and prismatic joints of the chain."""
        kinds = [j.type for j in self.machine.joints]
        return kinds.count("revolute"), kinds.count("prismatic")

    @property
    def theoretical_count(self) -> int:
        """``4R + 2P + 6`` (full poses) or ``4R + 2P + 3`` (positions), frames included."""
        revolute, prismatic = self.joint_counts
        return 4 * revolute + 2 * prismatic + (6 if self.full_pose else 3)

    def candidates(self, subset: str) -> list[int]:
        """The columns a parameter set estimates (before pruning)."""
        frames = list(range(self.n_frame))
        robot = range(self.robot_slice.start, self.robot_slice.stop)
        if subset == "none":
            return frames
        if subset == "offsets":
            offsets = {term.parameter for term in self.machine.error_terms if term.component == "offset"}
            return frames + [j for j in robot if j - self.n_frame in offsets]
        return frames + list(robot)

    def sigma(self, count: int, options: CalibrationOptions) -> np.ndarray:
        """The 1-sigma noise of every reading (count * reading_size,)."""
        per_pose = [options.noise] * 3 + ([options.rotation_noise] * 3 if self.full_pose else [])
        return np.tile(per_pose, count)

    def robot_errors(self, x: np.ndarray) -> np.ndarray:
        """The robot part ``e`` of a parameter vector."""
        return x[self.robot_slice]

    def tool_poses(self, q: np.ndarray, e: np.ndarray | None = None) -> np.ndarray:
        """(N, 4, 4) tip poses in the robot base."""
        return self.kinematics.tool_pose(q, e)

    def predict(self, q: np.ndarray, x: np.ndarray, frames: Frames) -> tuple[np.ndarray, np.ndarray]:
        """The predicted target poses in the instrument frame: positions (N, 3), rotations (N, 3, 3)."""
        actual = frames.applied(x[: self.n_frame], self.full_pose)
        poses = actual.instrument @ self.tool_poses(q, self.robot_errors(x)) @ actual.target
        return poses[:, :3, 3], poses[:, :3, :3]

    def evaluate(
        self, q: np.ndarray, x: np.ndarray, frames: Frames, positions: np.ndarray, rotations: np.ndarray | None,
        with_jacobian: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Residual ``observed - model`` (N * k,) and ``d model / dx`` (N * k, len(x)) at ``x``.

        The robot columns are ``d model / d twist · EIJ(q, e)``, exact at ``e``.
        """
        count = len(q)
        e = self.robot_errors(x)
        pose = self.tool_poses(q, e)
        measured_r = rotations if rotations is not None else np.eye(3)
        residual, d_twist, d_frames = self._frames(
            count, pose[:, :3, 3:4], pose[:, :3, :3], x[: self.n_frame].reshape(-1, 1), frames.instrument[:3, :3],
            frames.instrument[:3, 3:4], frames.target[:3, :3], frames.target[:3, 3:4], positions[:, :, None], measured_r,
        )
        if not with_jacobian:
            return residual.reshape(-1), None
        jacobian = np.zeros((count, self.reading_size, len(x)))
        jacobian[:, :, : self.n_frame] = d_frames
        jacobian[:, :, self.robot_slice] = d_twist @ self.kinematics.eij(q, e)
        return residual.reshape(-1), jacobian.reshape(count * self.reading_size, len(x))

    def random_configurations(self, count: int, seed: int = 0) -> np.ndarray:
        """Configurations drawn uniformly within the joint limits (±π when unlimited)."""
        rng = np.random.default_rng(seed)
        lows, highs = [], []
        for joint in self.machine.joints:
            if joint.type == "fixed":
                continue
            low, high = joint.limits if joint.limits is not None else ((-math.pi, math.pi) if joint.type == "revolute" else (-0.1, 0.1))
            lows.append(low)
            highs.append(high)
        low, high = np.array(lows), np.array(highs)
        return low + (high - low) * rng.random((count, len(low)))

    def generic_rank(self, subset: str, frames: Frames, options: CalibrationOptions, seed: int = 0) -> int:
        """The number of parameters of ``subset`` that well-spread postures identify.

        The rank of the weighted ``M`` (unit columns) on random postures within the joint limits,
        at the given target offset (a target on a joint axis hides that joint's parameters).
        """
        columns = self.candidates(subset)
        q = self.random_configurations(max(200, 2 * len(columns)), seed)
        x = np.zeros(len(self.parameters))
        positions, rotations = self.predict(q, x, frames)
        _, jacobian = self.evaluate(q, x, frames, positions, rotations if self.full_pose else None)
        weighted = jacobian[:, columns] / self.sigma(len(q), options)[:, None]
        norms = np.linalg.norm(weighted, axis=0)
        s = np.linalg.svd(weighted[:, norms > 0] / norms[norms > 0], compute_uv=False)
        return int(np.sum(s > s[0] * 1e-8)) if s.size else 0


def simulate_readings(
    model: SerialModel, q: np.ndarray, robot_errors: np.ndarray, frames: Frames, noise: float, angle_noise: float | None = None,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Readings of a robot with errors ``robot_errors`` seen in ``frames``, plus Gaussian noise.

    Returns:
        Positions (N, 3) and, for a full-pose model, orientations (N, 3, 3) perturbed by a
        random rotation vector of per-component sigma ``angle_noise`` (default ``noise / 0.1 m``).
    """
    rng = rng or np.random.default_rng(0)
    x = np.zeros(len(model.parameters))
    x[model.robot_slice] = robot_errors
    positions, rotations = model.predict(q, x, frames)
    positions = positions + noise * rng.standard_normal(positions.shape)
    if not model.full_pose:
        return positions, None
    from scipy.spatial.transform import Rotation

    sigma = angle_noise if angle_noise is not None else noise / DEFAULT_LEVER
    turn = Rotation.from_rotvec(sigma * rng.standard_normal((len(q), 3))).as_matrix()
    return positions, turn @ rotations


# ----------------------------------------------------------------------------------- fitting


@dataclass(frozen=True)
class Fit:
    """One fitted model.

    Attributes:
        subset: the parameter set (``full``, ``offsets``, ``none``).
        frames: the nominal frames the parameters are errors about (the registration).
        candidates: the columns the subset allows.
        kept: the columns estimated (after pruning), indices into the model's parameters.
        values: the full parameter vector (zero where not estimated).
        estimate: the final least-squares estimate of the kept columns.
        pruning: the pruning of the candidates, or None for registration only.
        inliers: (N,) the postures used (all, unless a robust loss rejected some).
        scale: with a robust loss, the robust scale ``σ̂`` of the weighted residuals, else None.
        correlation_tolerance: the pruning tolerance used.
        selection: with ``select = cv``: the cross-validated weighted residual RMS of each
            tolerance tried (infinite where a fold could not be fitted).
    """

    subset: str
    frames: Frames
    candidates: list[int]
    kept: list[int]
    values: np.ndarray
    estimate: Estimate
    pruning: PruningResult | None
    inliers: np.ndarray
    scale: float | None = None
    correlation_tolerance: float = 1e-3
    selection: dict[float, float] | None = None

    def actual_frames(self, full_pose: bool, n_frame: int) -> Frames:
        """The identified frames (nominal with the fitted errors folded in)."""
        return self.frames.applied(self.values[:n_frame], full_pose)


def _lm(
    model: SerialModel, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None, frames: Frames,
    columns: list[int], sigma: np.ndarray, options: CalibrationOptions, start: np.ndarray | None = None,
) -> tuple[np.ndarray, Estimate]:
    """Levenberg-Marquardt on ``columns`` (the others at zero); returns the full vector and the estimate."""
    n = len(model.parameters)

    def full(values: np.ndarray) -> np.ndarray:
        x = np.zeros(n)
        x[columns] = values
        return x

    def residual_and_jacobian(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        residual, jacobian = model.evaluate(q, full(values), frames, positions, rotations)
        return residual, jacobian[:, columns]

    scale = np.array([model.parameters[j].tolerance for j in columns])
    initial = np.zeros(len(columns)) if start is None else start[columns]
    try:
        estimate = refine_nonlinear(residual_and_jacobian, initial, scale, sigma, options.max_iterations)
    except KeyError as exc:  # scipy's MINPACK wrapper has no status for "tolerance too small" (info 6-8)
        raise SolverError(f"nonlinear least squares stopped at machine precision (MINPACK info {exc})") from exc
    return full(estimate.values), estimate


def _robust(
    model: SerialModel, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None, frames: Frames,
    columns: list[int], sigma: np.ndarray, options: CalibrationOptions, start: np.ndarray,
) -> tuple[np.ndarray, float]:
    """The robust fit of the module docstring: inlier mask (N,) and the robust scale σ̂.

    ``start`` is the least-squares solution; the loss's scale is ``σ̂`` of its residuals.
    """
    k = model.reading_size
    n = len(model.parameters)

    def weighted(values: np.ndarray) -> np.ndarray:  # (model - observed) / sigma
        x = np.zeros(n)
        x[columns] = values
        return -model.evaluate(q, x, frames, positions, rotations, with_jacobian=False)[0] / sigma

    def jacobian(values: np.ndarray) -> np.ndarray:
        x = np.zeros(n)
        x[columns] = values
        return model.evaluate(q, x, frames, positions, rotations)[1][:, columns] / sigma[:, None]

    values = start[columns]
    residual = weighted(values)
    scale = max(1.4826 * float(np.median(np.abs(residual))), 1e-12)  # about the least-squares solution
    for _ in range(ROBUST_ROUNDS):  # the scale shrinks as the outliers lose their grip; a few rounds settle it
        result = least_squares(
            weighted, values, jac=jacobian, method="trf", loss=options.loss, f_scale=scale,
            x_scale=np.array([model.parameters[j].tolerance for j in columns]), max_nfev=options.max_iterations * 10,
        )
        values, residual = result.x, result.fun
        previous, scale = scale, max(1.4826 * float(np.median(np.abs(residual))), 1e-12)
        if abs(previous - scale) <= 1e-3 * scale:
            break
    distance2 = np.sum((residual.reshape(-1, k) / scale) ** 2, axis=1)
    threshold = chi2.ppf(1.0 - 2.0 * norm.sf(options.outlier_k), k)
    return distance2 <= threshold, scale


def fit(
    model: SerialModel, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None, options: CalibrationOptions,
    kept: Sequence[int] | None = None,
) -> tuple[Fit, Fit]:
    """Register, prune and solve (steps 1-4 of the module docstring).

    Args:
        model: the measurement model.
        q: (N, n_q) configurations.
        positions: (N, 3) measured positions, instrument frame.
        rotations: (N, 3, 3) measured orientations, or None.
        options: the options (``options.parameters`` is the parameter set).
        kept: estimate these columns instead of pruning (e.g. the set of an earlier fit, so
            that repeated fits estimate the same parameters).

    Returns:
        The fit of ``options.parameters`` and the registration-only fit (the same object when the
        set is ``none``).

    Raises:
        IdentifiabilityError: too few readings for the parameter set, or pruning failed.
        SolverError: a least-squares solve did not converge.
    """
    selection = None
    if options.select == "cv" and options.parameters != "none" and kept is None:
        tolerance, selection = select_tolerance(model, q, positions, rotations, options)
        options = replace(options, correlation_tolerance=tolerance, select="none")
    sigma = model.sigma(len(q), options)
    nominal = model.tool_poses(q)
    frames = register(nominal, positions, rotations)
    frame_columns = list(range(model.n_frame))
    values, estimate = _lm(model, q, positions, rotations, frames, frame_columns, sigma, options)
    frames = frames.applied(values[: model.n_frame], model.full_pose)  # re-centre on the registration
    zero = np.zeros(len(model.parameters))
    everyone = np.ones(len(q), dtype=bool)
    registration = Fit("none", frames, frame_columns, frame_columns, zero.copy(), estimate, None, everyone)
    subset = options.parameters
    candidates = model.candidates(subset)
    fixed_set = kept is not None
    kept, pruning = (list(kept) if fixed_set else frame_columns), None
    if subset != "none" and not fixed_set:
        _, jacobian = model.evaluate(q, zero, frames, positions, rotations)
        weighted = jacobian[:, candidates] / sigma[:, None]
        pruning = prune(
            weighted, [model.parameters[j] for j in candidates], observability_ratio=options.observability_ratio,
            correlation_tolerance=options.correlation_tolerance, scale_by_tolerance=True,
        )
        kept = [candidates[j] for j in pruning.kept]
    if len(sigma) <= len(kept):
        raise IdentifiabilityError(f"{len(q)} postures give {len(sigma)} readings, which cannot identify {len(kept)} parameters; add postures")
    inliers, scale = everyone, None
    if options.loss != "linear":
        start, _ = _lm(model, q, positions, rotations, frames, kept, sigma, options)
        inliers, scale = _robust(model, q, positions, rotations, frames, kept, sigma, options, start)
        if not inliers.all():
            rows = np.repeat(inliers, model.reading_size)
            sub_rotations = None if rotations is None else rotations[inliers]
            if subset != "none" and not fixed_set:
                _, jacobian = model.evaluate(q[inliers], zero, frames, positions[inliers], sub_rotations)
                pruning = prune(
                    jacobian[:, candidates] / sigma[rows][:, None], [model.parameters[j] for j in candidates],
                    observability_ratio=options.observability_ratio, correlation_tolerance=options.correlation_tolerance,
                    scale_by_tolerance=True,
                )
                kept = [candidates[j] for j in pruning.kept]
            if rows.sum() <= len(kept):
                raise IdentifiabilityError(
                    f"after rejecting {int((~inliers).sum())} outlier postures, {int(inliers.sum())} remain: too few for {len(kept)} parameters"
                )
    if subset == "none" and inliers.all():
        return registration, registration
    use = inliers
    values, estimate = _lm(
        model, q[use], positions[use], None if rotations is None else rotations[use], frames, kept, sigma[np.repeat(use, model.reading_size)], options,
    )
    result = Fit(subset, frames, candidates, kept, values, estimate, pruning, inliers, scale, options.correlation_tolerance, selection)
    return result, (result if subset == "none" else registration)


def select_tolerance(
    model: SerialModel, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray | None, options: CalibrationOptions,
    grid: Sequence[float] = SELECT_GRID, folds: int = SELECT_FOLDS, seed: int = 1,
) -> tuple[float, dict[float, float]]:
    """The pruning tolerance of ``grid`` with the smallest cross-validated residual.

    Each tolerance is scored by ``folds``-fold cross-validation on the given postures: the RMS
    of the held-out residuals weighted by the noise (position and orientation alike). A tolerance
    for which a fold cannot be fitted (too few postures) scores infinity.

    Raises:
        IdentifiabilityError: no tolerance could be fitted on every fold.
    """
    base = replace(options, select="none")
    parts = fold_indices(len(q), min(folds, len(q)), seed)
    scores: dict[float, float] = {}
    for tolerance in grid:
        trial = replace(base, correlation_tolerance=tolerance)
        total, count = 0.0, 0
        try:
            for held in parts:
                rest = np.setdiff1d(np.arange(len(q)), held)
                result, _ = fit(model, q[rest], positions[rest], None if rotations is None else rotations[rest], trial)
                residual, _ = model.evaluate(
                    q[held], result.values, result.frames, positions[held], None if rotations is None else rotations[held], with_jacobian=False,
                )
                total += float(np.sum((residual / model.sigma(len(held), options)) ** 2))
                count += residual.size
            scores[tolerance] = math.sqrt(total / count)
        except KincalError:
            scores[tolerance] = math.inf
    best = min(scores, key=scores.get)
    if not math.isfinite(scores[best]):
        raise IdentifiabilityError(f"--select cv: no pruning tolerance of {list(grid)} could be fitted on every one of {len(parts)} folds; add postures")
    return best, scores


# ----------------------------------------------------------------------------------- data


@dataclass(frozen=True)
class PreparedData:
    """Measurements mapped onto the chain's configuration vector.

    Attributes:
        measurements: the file's contents.
        q: (N, n_q) configurations, in the order of the machine's moving joints.
        ignored: joint columns that are not on the calibrated chain (other branches).
        warnings: messages for the user (joint limits, joints that never move).
    """

    measurements: JointMeasurements
    q: np.ndarray
    ignored: tuple[str, ...]
    warnings: tuple[str, ...]

    @property
    def positions(self) -> np.ndarray:
        return self.measurements.positions

    @property
    def rotations(self) -> np.ndarray | None:
        return self.measurements.rotations() if self.measurements.full_pose else None


def joint_kinds(urdf_path: Path) -> dict[str, str]:
    """The URDF's moving joints and the kind of their value (``length`` or ``angle``)."""
    from kincal.machine_description import read_urdf

    _, joints = read_urdf(Path(urdf_path))
    return {name: ("length" if j.type == "prismatic" else "angle") for name, j in joints.items() if j.type != "fixed"}


def parse_fixed(items: Sequence[str], machine: Machine, length_unit: str = "m", angle_unit: str = "rad") -> dict[str, float]:
    """``NAME=VALUE`` options: chain joints held at a value, in the file's units (or with a unit: ``0.1 m``, ``30 deg``).

    Raises:
        ConfigError: not ``NAME=VALUE``, a joint that is not a moving joint of the chain, a value
            that is not a number.
    """
    from kincal.units import parse_quantity

    moving = machine.moving_joints
    fixed: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise ConfigError(f"--fix expects NAME=VALUE, got {item!r}")
        if name not in moving:
            raise ConfigError(f"--fix {name}: not a moving joint of the chain {machine.root} -> {machine.tool}; chain joints: {', '.join(moving)}")
        kind = "length" if machine.joint(name).type == "prismatic" else "angle"
        unit = length_unit if kind == "length" else angle_unit
        try:
            fixed[name] = float(value) * unit_factor(unit, kind)
        except ValueError:
            fixed[name] = parse_quantity(value, kind, f"--fix {name}")
    return fixed


def prepare(
    machine: Machine, measurements: JointMeasurements, fixed: Mapping[str, float] | None = None,
) -> PreparedData:
    """Map the file's joint columns onto the chain and check the postures.

    Raises:
        MeasurementFileError: a chain joint neither in the file nor fixed, a joint both in the file
            and fixed, or a target that does not move (every row the same posture).
    """
    fixed = dict(fixed or {})
    moving = machine.moving_joints
    where = str(measurements.path)
    both = [name for name in fixed if name in measurements.joint_names]
    if both:
        raise MeasurementFileError(f"joint(s) {', '.join(both)} have a column and a --fix value; give one of them", where)
    missing = [name for name in moving if name not in measurements.joint_names and name not in fixed]
    if missing:
        raise MeasurementFileError(f"missing joint column(s) {', '.join(missing)} (on the calibrated chain); give them, or fix them with --fix NAME=VALUE", where)
    q = np.empty((measurements.count, len(moving)))
    for i, name in enumerate(moving):
        q[:, i] = fixed[name] if name in fixed else measurements.column(name)
    ignored = tuple(name for name in measurements.joint_names if name not in moving)
    lines = measurements.lines
    if measurements.count > 1 and np.all(np.ptp(q, axis=0) == 0.0):
        raise MeasurementFileError(
            f"the target does not move: all {measurements.count} rows have the same joint values (lines {lines[0]}-{lines[-1]}); "
            "measure the target at different postures", where,
        )
    warnings: list[str] = []
    for i, name in enumerate(moving):
        joint = machine.joint(name)
        if joint.limits is not None:
            low, high = joint.limits
            outside = (q[:, i] < low - 1e-9) | (q[:, i] > high + 1e-9)
            if outside.any():
                unit = "m" if joint.type == "prismatic" else "rad"
                rows = ", ".join(str(v) for v in lines[outside][:20]) + (", ..." if outside.sum() > 20 else "")
                warnings.append(f"{where}: joint '{name}' is outside its URDF limits [{low:.6g}, {high:.6g}] {unit} on {int(outside.sum())} row(s): line(s) {rows}")
        if measurements.count > 1 and np.ptp(q[:, i]) == 0.0 and name not in fixed:
            warnings.append(f"{where}: joint '{name}' has the same value on every row; its parameters are not seen")
    return PreparedData(measurements, q, ignored, tuple(warnings))


def check_target_moves(data: PreparedData, options: CalibrationOptions) -> None:
    """Reject data whose measured target does not move beyond the noise.

    Raises:
        IdentifiabilityError: the measured points all lie within 10 noise sigmas of their mean.
    """
    spread = float(np.max(np.linalg.norm(data.positions - data.positions.mean(axis=0), axis=1)))
    if spread < 10.0 * options.noise:
        raise IdentifiabilityError(
            f"the measured target does not move: every point of {data.measurements.path} is within {spread * 1e3:.3g} mm of their mean "
            f"(noise {options.noise * 1e3:.3g} mm); check that the target is on the tool and the instrument tracks it"
        )


# ----------------------------------------------------------------------------------- results


def residual_stats(observed: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    """Per-posture distance statistics: RMS (``sqrt(mean |d_i|^2)``, FIGAROH's RMSE), mean, max, m."""
    distance = np.linalg.norm(observed - predicted, axis=1)
    if not distance.size:
        return {"rms": float("nan"), "mean": float("nan"), "max": float("nan"), "count": 0}
    return {"rms": float(np.sqrt(np.mean(distance**2))), "mean": float(distance.mean()), "max": float(distance.max()), "count": int(distance.size)}


def angle_stats(observed: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    """Per-posture rotation-angle statistics, rad."""
    angle = np.linalg.norm(rotation_error(predicted, observed), axis=1)
    return {"rms": float(np.sqrt(np.mean(angle**2))), "max": float(angle.max()), "count": int(angle.size)}


@dataclass
class Evaluation:
    """Residuals of the registration-only and the calibrated models on one set of postures."""

    before: dict[str, float]
    after: dict[str, float]
    distances_before: np.ndarray
    distances_after: np.ndarray
    lines: np.ndarray
    angle_before: dict[str, float] | None = None
    angle_after: dict[str, float] | None = None

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"before": self.before, "after": self.after}
        if self.angle_before is not None:
            out["angle_before"], out["angle_after"] = self.angle_before, self.angle_after
        return out


@dataclass
class CrossValidation:
    """K-fold cross-validation of the three parameter sets on one file.

    Attributes:
        folds: the number of folds (K = N is leave-one-out).
        seed: the seed of the shuffle that assigns postures to folds.
        results: per parameter set: ``train_rms`` (mean over folds of the training RMS),
            ``rms`` (held-out RMS pooled over every posture), ``max``, ``kept`` (parameter
            counts per fold), ``tolerances`` (the pruning tolerance of each fold: chosen inside
            the fold with ``select = cv``, so the estimate stays honest), the per-posture
            held-out ``distances``.
    """

    folds: int
    seed: int
    results: dict[str, dict[str, Any]]

    def as_dict(self) -> dict[str, Any]:
        return {
            "folds": self.folds, "seed": self.seed,
            "results": {k: {kk: (vv.tolist() if isinstance(vv, np.ndarray) else vv) for kk, vv in v.items()} for k, v in self.results.items()},
        }


@dataclass
class SerialCalibration:
    """A serial calibration: the data, the fitted models and how well they predict.

    Attributes:
        urdf_path: the robot's URDF.
        model: the measurement model.
        options: the options.
        data: the training data.
        fit: the fitted model of ``options.parameters``.
        registration: the registration-only fit (the "before" model).
        identifiable: the parameter counts: ``theoretical`` (formula), ``generic`` (rank on
            well-spread postures, for the chosen set), ``kept``.
        training: residuals on the training data, before and after (all postures, rejected included).
        validation: on a held-out file, or None.
        cross_validation: or None.
        warnings: messages for the user.
        timings: seconds per phase.
    """

    urdf_path: Path
    model: SerialModel
    options: CalibrationOptions
    data: PreparedData
    fit: Fit
    registration: Fit
    identifiable: dict[str, Any]
    training: Evaluation
    validation: Evaluation | None = None
    validation_path: Path | None = None
    cross_validation: CrossValidation | None = None
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def machine(self) -> Machine:
        return self.model.machine

    @property
    def frames(self) -> Frames:
        """The identified instrument pose and target offset."""
        return self.fit.actual_frames(self.model.full_pose, self.model.n_frame)

    @property
    def robot_errors(self) -> np.ndarray:
        """The identified robot error vector ``e`` (zero where not estimated)."""
        return self.model.robot_errors(self.fit.values)

    @property
    def rejected_lines(self) -> list[int]:
        """File lines of the postures a robust loss rejected."""
        return [int(v) for v in self.data.measurements.lines[~self.fit.inliers]]

    def predict(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted target positions (N, 3) and orientations (N, 3, 3), instrument frame."""
        return self.model.predict(q, self.fit.values, self.fit.frames)

    def extra_joints(self) -> list[ExtraJoint]:
        """The measurement frames as fixed joints: ``instrument -> root`` and ``tip -> target``."""
        frames = self.frames
        root, tip = self.machine.root, self.machine.tool
        return [
            ExtraJoint(f"{INSTRUMENT_LINK}_joint", INSTRUMENT_LINK, root, frames.instrument),
            ExtraJoint(f"{TARGET_LINK}_joint", tip, TARGET_LINK, frames.target),
        ]

    def calibrated_urdf(self) -> str:
        """The URDF text of the calibrated robot with the ``instrument`` and ``target`` links.

        Pinocchio's (or any URDF library's) forward kinematics from ``instrument`` to ``target``
        at joint values ``q`` is :meth:`predict` at ``q``.
        """
        return calibrated_urdf(self.machine, self.robot_errors, extra_joints=self.extra_joints())


# ----------------------------------------------------------------------------------- the pipeline


def load_serial(urdf_path: str | Path, tip: str | None = None) -> Machine:
    """The serial machine of a bare URDF (only the chain root -> tip).

    Raises:
        MachineDefinitionError, UnknownNameError: not a URDF, or the tip is not one of its links.
        MachineDefinitionError: the URDF already has a link named ``instrument`` or ``target``.
    """
    from kincal.machine_description import read_urdf

    urdf_path = Path(urdf_path)
    if urdf_path.suffix.lower() != ".urdf":
        raise MachineDefinitionError("expected a URDF file (*.urdf)", str(urdf_path))
    machine = load_machine(urdf_path, tool=tip)
    root, joints = read_urdf(urdf_path)
    links = {root} | {j.child for j in joints.values()}
    taken = [name for name in (INSTRUMENT_LINK, TARGET_LINK) if name in links]
    if taken:
        raise MachineDefinitionError(
            f"the URDF already has link(s) {', '.join(taken)}; the calibrated URDF adds links '{INSTRUMENT_LINK}' and '{TARGET_LINK}'; rename them",
            str(urdf_path),
        )
    return machine


def read_measurements(
    machine: Machine, path: str | Path, fixed: Mapping[str, float] | None = None, length_unit: str = "m", angle_unit: str = "rad",
) -> PreparedData:
    """Read and prepare a joint + measurement CSV for ``machine`` (see :mod:`kincal.joint_csv`)."""
    kinds = joint_kinds(machine.urdf_path)
    fixed = dict(fixed or {})
    required = [name for name in machine.moving_joints if name not in fixed]
    measurements = read_joint_csv(path, kinds, required, length_unit=length_unit, angle_unit=angle_unit)
    return prepare(machine, measurements, fixed)


def calibrate(
    model: SerialModel,
    data: PreparedData,
    options: CalibrationOptions | None = None,
    *,
    validation: PreparedData | None = None,
    cross_validate: int | None = None,
    seed: int = 0,
) -> SerialCalibration:
    """Calibrate a serial robot (the module docstring).

    Args:
        model: the measurement model (:class:`SerialModel` of :func:`load_serial`'s machine).
        data: the training data (:func:`read_measurements`).
        options: the options (default: :class:`CalibrationOptions`).
        validation: held-out data: residuals before (registration only) and after.
        cross_validate: K-fold cross-validation of the three parameter sets on ``data`` (K = N
            is leave-one-out).
        seed: the shuffle of the cross-validation folds.

    Raises:
        IdentifiabilityError: too few postures, a target that does not move, pruning failed.
        SolverError: a solve did not converge.
        MeasurementFileError: the data's readings (position or pose) are not the model's.
    """
    options = options or CalibrationOptions()
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - clock
        clock = now

    full_pose = data.measurements.full_pose
    urdf_path = model.machine.urdf_path
    if model.full_pose != full_pose:
        raise MeasurementFileError("the data's readings (position or pose) do not match the model's", str(data.measurements.path))
    check_target_moves(data, options)
    registration_frames = register(model.tool_poses(data.q), data.positions, data.rotations)
    generic = model.generic_rank(options.parameters, registration_frames, options)
    readings = data.measurements.count * model.reading_size
    if readings <= generic:
        needed = generic // model.reading_size + 1
        raise IdentifiabilityError(
            f"{data.measurements.count} postures give {readings} readings, fewer than the {generic} parameters of the "
            f"'{options.parameters}' model need; measure at least {needed} postures (three times as many, well spread, is better)"
        )
    lap("graph")
    result, registration = fit(model, data.q, data.positions, data.rotations, options)
    lap("fit")
    warnings = list(data.warnings)
    identifiable = {
        "theoretical": model.theoretical_count if options.parameters == "full" else None,
        "formula": ("4R + 2P + 6" if full_pose else "4R + 2P + 3") if options.parameters == "full" else None,
        "revolute": model.joint_counts[0], "prismatic": model.joint_counts[1],
        "generic": generic, "kept": len(result.kept), "correlation_tolerance": result.correlation_tolerance,
        "selection": None if result.selection is None else {repr(k): v for k, v in result.selection.items()},
    }
    if len(result.kept) < generic and result.selection is None:
        warnings.append(
            f"these postures identify {len(result.kept)} of the {generic} parameters well-spread postures would; "
            "the pruning report says which fell below the threshold and why (add postures that move them)"
        )
    training = _evaluation(model, result, registration, data)
    calibration = SerialCalibration(urdf_path, model, options, data, result, registration, identifiable, training, warnings=warnings)
    if validation is not None:
        if validation.measurements.full_pose != full_pose:
            raise MeasurementFileError("the validation file has other reading columns than the training file", str(validation.measurements.path))
        calibration.validation = _evaluation(model, result, registration, validation)
        calibration.validation_path = validation.measurements.path
        calibration.warnings.extend(validation.warnings)
        lap("validation")
    if cross_validate:
        calibration.cross_validation = cross_validation(model, data, options, cross_validate, seed)
        lap("cross_validation")
    calibration.timings = timings
    return calibration


def _evaluation(model: SerialModel, result: Fit, registration: Fit, data: PreparedData) -> Evaluation:
    before_p, before_r = model.predict(data.q, registration.values, registration.frames)
    after_p, after_r = model.predict(data.q, result.values, result.frames)
    evaluation = Evaluation(
        residual_stats(data.positions, before_p), residual_stats(data.positions, after_p),
        np.linalg.norm(data.positions - before_p, axis=1), np.linalg.norm(data.positions - after_p, axis=1), data.measurements.lines,
    )
    if model.full_pose:
        evaluation.angle_before = angle_stats(data.rotations, before_r)
        evaluation.angle_after = angle_stats(data.rotations, after_r)
    return evaluation


def fold_indices(count: int, folds: int, seed: int = 0) -> list[np.ndarray]:
    """Postures (0-based) of each of ``folds`` nearly equal folds, after a seeded shuffle."""
    if not 2 <= folds <= count:
        raise ConfigError(f"cross-validation needs 2 <= K <= {count} (the number of postures), got {folds}")
    order = np.random.default_rng(seed).permutation(count)
    return [np.sort(part) for part in np.array_split(order, folds)]


def cross_validation(
    model: SerialModel, data: PreparedData, options: CalibrationOptions, folds: int, seed: int = 0,
    subsets: Sequence[str] = SUBSETS[::-1],
) -> CrossValidation:
    """K-fold cross-validation: every posture is predicted by models fitted without it.

    Each fold repeats the whole pipeline (registration, pruning, solve) on the other postures,
    for each parameter set; the held-out RMS is pooled over every posture.

    Raises:
        KincalError: a fold failed (the fold is named).
    """
    parts = fold_indices(data.measurements.count, folds, seed)
    rotations = data.rotations
    results: dict[str, dict[str, Any]] = {}
    for subset in subsets:
        sub_options = options.with_parameters(subset)
        distances = np.zeros(data.measurements.count)
        train, kept, tolerances = [], [], []
        for number, held in enumerate(parts):
            rest = np.setdiff1d(np.arange(data.measurements.count), held)
            sub_r = None if rotations is None else rotations[rest]
            try:
                result, _ = fit(model, data.q[rest], data.positions[rest], sub_r, sub_options)
            except KincalError as exc:
                raise type(exc)(f"cross-validation fold {number + 1} of {folds} ({SUBSET_LABELS[subset]}): {exc.message}", exc.where) from exc
            predicted, _ = model.predict(data.q[held], result.values, result.frames)
            distances[held] = np.linalg.norm(data.positions[held] - predicted, axis=1)
            fitted, _ = model.predict(data.q[rest], result.values, result.frames)
            train.append(residual_stats(data.positions[rest], fitted)["rms"])
            kept.append(len(result.kept))
            tolerances.append(result.correlation_tolerance)
        results[subset] = {
            "label": SUBSET_LABELS[subset], "rms": float(np.sqrt(np.mean(distances**2))), "max": float(distances.max()),
            "train_rms": float(np.mean(train)), "kept": kept, "tolerances": tolerances, "distances": distances,
        }
    return CrossValidation(folds, seed, results)


# ----------------------------------------------------------------------------------- output


def parameter_table(calibration: SerialCalibration) -> list[dict[str, Any]]:
    """One entry per parameter: name, index, source, unit, tolerance, status, merged_into, identified, sigma."""
    model, result = calibration.model, calibration.fit
    kept_sigma = dict(zip(result.kept, result.estimate.sigma))
    steps = {}
    if result.pruning is not None:
        for step in result.pruning.steps:
            steps[result.candidates[step.parameter]] = step
    terms = {term.parameter + model.n_frame: term for term in model.machine.error_terms}
    rows = []
    for j, parameter in enumerate(model.parameters):
        entry: dict[str, Any] = {
            "name": parameter.name, "index": parameter.index, "source": parameter.source, "unit": parameter.unit,
            "tolerance": parameter.tolerance, "preferred": parameter.preferred, "meaning": parameter.meaning,
        }
        if j in terms:
            entry["joint"], entry["component"] = terms[j].joint, terms[j].component
        if j in kept_sigma:
            entry.update(status="kept", identified=float(result.values[j]), sigma=float(kept_sigma[j]))
        elif j in steps:
            step = steps[j]
            merged = {model.parameters[result.candidates[k]].name: c for k, c in step.merged_into.items()}
            entry.update(status=step.status, identified=None, sigma=None, reason=step.reason)
            if step.status == "correlated":
                entry["merged_into"] = merged
        else:
            entry.update(status="excluded", identified=None, sigma=None, reason=f"not in the '{result.subset}' parameter set")
        rows.append(entry)
    return rows


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN or infinity)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _pose_dict(matrix: np.ndarray) -> dict[str, Any]:
    from scipy.spatial.transform import Rotation

    rpy = Rotation.from_matrix(matrix[:3, :3]).as_euler("xyz")  # URDF rpy: R = Rz(y) Ry(p) Rx(r) = extrinsic xyz
    return {
        "xyz": matrix[:3, 3].tolist(), "rpy": rpy.tolist(), "quaternion_xyzw": matrix_quaternion(matrix[None, :3, :3])[0].tolist(),
        "matrix": matrix.tolist(),
    }


def results_document(calibration: SerialCalibration) -> dict[str, Any]:
    """The content of ``results.json`` (documented in docs/serial-calibration.md)."""
    model, result, options = calibration.model, calibration.fit, calibration.options
    frames = calibration.frames
    data = calibration.data
    per_pose = [
        {"line": int(line), "before": float(b), "after": float(a), "rejected": bool(not inlier)}
        for line, b, a, inlier in zip(data.measurements.lines, calibration.training.distances_before, calibration.training.distances_after, result.inliers)
    ]
    document: dict[str, Any] = {
        "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "kincal_version": kincal.__version__,
        "urdf": str(calibration.urdf_path), "measurements": str(data.measurements.path),
        "root": model.machine.root, "tip": model.machine.tool, "chain": list(model.machine.moving_joints),
        "ignored_columns": list(data.ignored), "readings": "pose" if model.full_pose else "position",
        "options": {
            "parameters": options.parameters, "noise": options.noise, "angle_noise": options.rotation_noise if model.full_pose else None,
            "loss": options.loss, "outlier_k": options.outlier_k, "observability_ratio": options.observability_ratio,
            "correlation_tolerance": options.correlation_tolerance, "select": options.select,
        },
        "postures": data.measurements.count, "rejected_lines": calibration.rejected_lines,
        "identifiable": calibration.identifiable,
        "residual_variance": result.estimate.residual_variance,
        "condition_number": None if result.pruning is None else result.pruning.condition_number,
        "iterations": result.estimate.iterations,
        "instrument_pose": _pose_dict(frames.instrument), "target_pose": _pose_dict(frames.target),
        "registration": {"instrument_pose": _pose_dict(result.frames.instrument), "target_pose": _pose_dict(result.frames.target)},
        "residuals": {"training": calibration.training.as_dict()},
        "per_pose": per_pose,
        "error_sources": parameter_table(calibration),
        "warnings": calibration.warnings,
        "timings": calibration.timings,
    }
    if calibration.validation is not None:
        document["residuals"]["validation"] = {"file": str(calibration.validation_path), **calibration.validation.as_dict()}
    if calibration.cross_validation is not None:
        document["residuals"]["cross_validation"] = calibration.cross_validation.as_dict()
    return document


def _figure_png(calibration: SerialCalibration) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    training = calibration.training
    figure, axis = plt.subplots(figsize=(9, 3.6), dpi=100)
    index = np.arange(len(training.lines))
    axis.bar(index - 0.2, training.distances_before * 1e3, 0.4, label="registration only", color="#c8a2a2")
    axis.bar(index + 0.2, training.distances_after * 1e3, 0.4, label="calibrated", color="#4c72b0")
    rejected = ~calibration.fit.inliers
    if rejected.any():
        axis.plot(index[rejected] + 0.2, training.distances_after[rejected] * 1e3, "rx", label="rejected")
    axis.set_xticks(index[:: max(1, len(index) // 20)])
    axis.set_xticklabels([str(v) for v in training.lines[:: max(1, len(index) // 20)]], fontsize=7)
    axis.set_xlabel("posture (file line)")
    axis.set_ylabel("position residual (mm)")
    axis.legend(fontsize=8)
    axis.grid(axis="y", alpha=0.3)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def report_html(calibration: SerialCalibration) -> str:
    """A self-contained HTML report: summary, residuals, frames, parameters, pruning, per-posture plot."""
    esc = html.escape
    model, result = calibration.model, calibration.fit
    mm = lambda value: f"{value * 1e3:.3f}"  # noqa: E731
    rows = [
        ("training (all postures)", calibration.training.before, calibration.training.after),
    ]
    if calibration.validation is not None:
        rows.append((f"held-out file {calibration.validation_path.name}", calibration.validation.before, calibration.validation.after))
    residual_rows = "".join(
        f"<tr><td>{esc(label)}</td><td>{b['count']}</td><td>{mm(b['rms'])}</td><td>{mm(a['rms'])}</td><td>{mm(b['max'])}</td><td>{mm(a['max'])}</td></tr>"
        for label, b, a in rows
    )
    for label, evaluation in (("training", calibration.training), ("held-out", calibration.validation)):
        if evaluation is not None and evaluation.angle_after is not None:
            b, a = evaluation.angle_before, evaluation.angle_after
            residual_rows += (f"<tr><td>{label}: orientation (mrad)</td><td>{a['count']}</td><td>{mm(b['rms'])}</td><td>{mm(a['rms'])}</td>"
                              f"<td>{mm(b['max'])}</td><td>{mm(a['max'])}</td></tr>")
    cv = ""
    if calibration.cross_validation is not None:
        c = calibration.cross_validation
        cv_rows = "".join(
            f"<tr><td>{esc(v['label'])}</td><td>{mm(v['train_rms'])}</td><td>{mm(v['rms'])}</td><td>{mm(v['max'])}</td>"
            f"<td>{min(v['kept'])}-{max(v['kept'])}</td></tr>" for v in c.results.values()
        )
        cv = (f"<h2>Cross-validation ({c.folds}-fold, seed {c.seed})</h2><table><tr><th>model</th><th>training RMS (mm)</th>"
              f"<th>held-out RMS (mm)</th><th>held-out max (mm)</th><th>parameters</th></tr>{cv_rows}</table>")
    frames = calibration.frames
    frame_rows = ""
    for label, matrix in (("instrument → " + model.machine.root, frames.instrument), (model.machine.tool + " → target", frames.target)):
        pose = _pose_dict(matrix)
        frame_rows += (f"<tr><td>{esc(label)}</td><td>{' '.join(f'{v:.6f}' for v in pose['xyz'])}</td>"
                       f"<td>{' '.join(f'{v:.6f}' for v in pose['rpy'])}</td></tr>")
    table = parameter_table(calibration)
    kept_rows, pruned_rows = "", ""
    for entry in table:
        kind = "angle" if entry["unit"] == "rad" else "length"
        if entry["status"] == "kept":
            unit = "mm" if kind == "length" else "mrad"
            value, sigma = entry["identified"] * 1e3, entry["sigma"] * 1e3
            kept_rows += f"<tr><td>{esc(entry['name'])}</td><td>{esc(entry['source'])}</td><td>{value:.4f}</td><td>{sigma:.4f}</td><td>{unit}</td></tr>"
        elif entry["status"] in ("unobservable", "correlated"):
            pruned_rows += f"<tr><td>{esc(entry['name'])}</td><td>{esc(entry['status'])}</td><td>{esc(entry['reason'])}</td></tr>"
    warnings = "".join(f"<li>{esc(w)}</li>" for w in calibration.warnings) or "<li>none</li>"
    rejected = ", ".join(str(v) for v in calibration.rejected_lines) or "none"
    ident = calibration.identifiable
    count_line = f"{ident['kept']} identified (well-spread postures: {ident['generic']}"
    if ident.get("theoretical") is not None:
        count_line += f"; theory {ident['formula']} = {ident['theoretical']}"
    count_line += ")"
    png = _figure_png(calibration)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>kincal calibration: {esc(model.machine.name)}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}}table{{border-collapse:collapse;margin:0.5em 0 1.5em}}
td,th{{border:1px solid #ccc;padding:2px 8px;font-size:13px;text-align:left}}th{{background:#f0f0f0}}</style></head><body>
<h1>Calibration of {esc(model.machine.name)}</h1>
<p>URDF <code>{esc(str(calibration.urdf_path))}</code>, chain {esc(model.machine.root)} → {esc(model.machine.tool)}
({ident['revolute']} revolute, {ident['prismatic']} prismatic joints); data <code>{esc(str(calibration.data.measurements.path))}</code>,
{calibration.data.measurements.count} postures of {'poses' if model.full_pose else 'positions'}; parameter set
<b>{esc(SUBSET_LABELS[result.subset])}</b>, loss {esc(calibration.options.loss)}, noise {calibration.options.noise * 1e3:.3g} mm.</p>
<p>Parameters: {esc(count_line)}; residual ratio s = {math.sqrt(result.estimate.residual_variance):.3g}
(weighted residual RMS: 1 when the noise model is right); rejected rows (file lines): {esc(rejected)}.</p>
<h2>Position residuals (distance per posture)</h2>
<table><tr><th>set</th><th>postures</th><th>RMS before (mm)</th><th>RMS after (mm)</th><th>max before (mm)</th><th>max after (mm)</th></tr>{residual_rows}</table>
<p>Before: nominal geometry with the instrument and target frames fitted (registration only). After: the calibrated model.</p>
{cv}
<img alt="per-posture residuals" src="data:image/png;base64,{png}">
<h2>Measurement frames</h2>
<table><tr><th>frame</th><th>xyz (m)</th><th>rpy (rad)</th></tr>{frame_rows}</table>
<h2>Identified parameters</h2>
<p>Frame errors are relative to the registration; robot errors are the deviations of joint origins and offsets
(<code>T_origin · Trans · Rx Ry Rz · Motion(q + offset)</code>).</p>
<table><tr><th>name</th><th>source</th><th>value</th><th>sigma</th><th>unit</th></tr>{kept_rows}</table>
<h2>Pruned parameters</h2>
<table><tr><th>name</th><th>status</th><th>reason</th></tr>{pruned_rows or '<tr><td colspan=3>none</td></tr>'}</table>
<h2>Warnings</h2><ul>{warnings}</ul>
</body></html>
"""


def check_output_dir(out: Path) -> None:
    """Refuse an ``--out`` that exists and is neither empty nor an earlier calibration's output.

    Raises:
        ConfigError: the folder would be overwritten.
    """
    out = Path(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise ConfigError("--out must be a folder; a file of that name exists", str(out))
    if any(out.iterdir()) and not _is_calibration_output(out):
        raise ConfigError("refusing to replace a folder that is not empty and was not written by kincal calibrate; choose another --out", str(out))


def _is_calibration_output(out: Path) -> bool:
    try:
        return json.loads((out / "results.json").read_text(encoding="utf-8")).get("schema") == SCHEMA
    except (OSError, ValueError, AttributeError):
        return False


def write_outputs(calibration: SerialCalibration, out: str | Path) -> list[Path]:
    """Write the calibrated URDF, ``results.json`` and ``report.html`` into ``out``.

    Everything is written into a temporary folder beside ``out``, which then replaces it: a
    failure leaves ``out`` as it was.

    Raises:
        ConfigError: ``out`` exists and is neither empty nor an earlier calibration's output.
    """
    out = Path(out)
    check_output_dir(out)
    urdf_text = calibration.calibrated_urdf()  # first: if it fails, nothing is written
    document = results_document(calibration)
    report = report_html(calibration)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    umask = os.umask(0)
    os.umask(umask)
    try:
        names = [calibration.urdf_path.name, "results.json", "report.html"]
        for name, text in zip(names, (urdf_text, json.dumps(_finite(document), indent=2) + "\n", report)):
            write_text_atomic(staging / name, text)
            os.chmod(staging / name, 0o666 & ~umask)  # mkstemp makes 0600 files; give the user's usual mode
        os.chmod(staging, 0o777 & ~umask)
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            os.rmdir(old)
            os.replace(out, old)
        os.replace(staging, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return [out / name for name in names]
