"""Residual error after compensation: what each strategy leaves on the true machine.

:func:`compare_strategies` drives the true machine (the experiment's simulated one) with the
commands of each strategy's NC (:class:`kincal.compensation.strategies.NcModel`; the machine's motion is
simulated exactly, :func:`kincal.compensation.strategies.machine_motion`) and reports

- the readings of an ideal instrument (zero instrument ES) on the experiment's set-ups: the
  reading minus the reading at the target, ``r = g(T_actual) - g(T_target)``; for a ball bar
  on a circle the radial error ``|p_actual - c| - L``;
- the tool position error ``|p_actual - p_target|`` on validation poses which the
  identification did not use: drawn uniformly in the workspace box, or, for a serial machine
  without one (a bare URDF), the nominal tool poses at joint values drawn uniformly within the
  joint limits (:func:`validation_targets`);
- optionally the tool pose error on the user's own targets (a trajectory of tool poses or of
  joint targets, :class:`kincal.compensation.trajectory_files.Targets`);
- beside the simulated validation RMS, the one the identification alone predicts
  (:mod:`kincal.compensation.expected_residual`).

Units: SI (m, rad).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from kincal.compensation.expected_residual import ExpectedResidual, expected_residual, validation_eij
from kincal.compensation.shrinkage import shrink as posterior_of
from kincal.compensation.strategies import (
    STRATEGIES,
    Compensation,
    NcModel,
    compensate,
    identify_nc_subset,
    machine_motion,
    strategy_b,
)
from kincal.compensation.trajectory_files import Targets
from kincal.errors import CompensationError, ConfigError, PoseError
from kincal.identification.pipeline import Identification
from kincal.model.kinematics import Kinematics
from kincal.model.machine import Machine
from kincal.model.spatial import rotation_error
from kincal.model.task_poses import poses_from_task
from kincal.model.tool_axis import angle_between, has_tool_axis


@dataclass(frozen=True)
class SetupResidual:
    """Residual readings of an ideal instrument when the compensated NC drives the true machine.

    Attributes:
        label: ``instrument/setup``.
        angles: the angle of each sample (rad; a ball-bar circle's ``θ``), or the sample index.
        values: (samples, reading_size) the reading minus the reading at the target (for a
            ball bar the radial error), instrument ES zero, SI.
    """

    label: str
    angles: np.ndarray
    values: np.ndarray

    @property
    def peak_to_valley(self) -> float:
        """``max - min`` over the samples (first reading component), SI."""
        return float(np.ptp(self.values[:, 0]))

    @property
    def rms(self) -> float:
        """Root mean square over every sample and component, SI."""
        return float(np.sqrt(np.mean(self.values**2)))


@dataclass(frozen=True)
class PoseResidual:
    """The tool pose error on a set of targets when the compensated NC drives the true machine.

    Attributes:
        position: (N,) ``|p_actual - p_target|``, m.
        rotation: (N,) the angle of ``R_actual R_target^T`` (a tool-axis task: between the tool axes), rad.
    """

    position: np.ndarray
    rotation: np.ndarray

    @property
    def position_rms(self) -> float:
        """RMS of the position errors, m."""
        return float(np.sqrt(np.mean(self.position**2)))

    @property
    def position_max(self) -> float:
        """Largest position error, m."""
        return float(self.position.max())

    @property
    def rotation_max(self) -> float:
        """Largest rotation error, rad."""
        return float(self.rotation.max())


@dataclass(frozen=True)
class StrategyResidual:
    """One strategy's residual error on the true machine.

    Attributes:
        compensation: the compensation.
        circles: the radial error of the tool point on each circle of the experiment (a set-up
            with ``table_ball``, ``radius``, ``u``, ``v``: the ball bar), by ``instrument/setup``.
        setups: the residual readings of every set-up as the experiment defines it (a tool ball
            away from the tool point also sees the tool's rotation, which a machine that does not
            command rotations cannot correct).
        validation: (N,) tool position error ``|p_actual - p_target|`` on the validation poses, m.
        targets: the tool pose error on the caller's targets (a trajectory), when given.
        predicted: the validation RMS the identification predicts (no true machine needed), when computed.
    """

    compensation: Compensation
    circles: dict[str, SetupResidual]
    setups: dict[str, SetupResidual]
    validation: np.ndarray
    targets: PoseResidual | None = None
    predicted: ExpectedResidual | None = None

    @property
    def validation_rms(self) -> float:
        """RMS of the validation position errors, m."""
        return float(np.sqrt(np.mean(self.validation**2)))

    @property
    def validation_max(self) -> float:
        """Largest validation position error, m."""
        return float(self.validation.max())


def validation_poses(machine: Machine, count: int = 200, seed: int = 20240501) -> np.ndarray:
    """``count`` random tool poses (N, 4, 4), uniform in the workspace box.

    Raises:
        ConfigError: the machine has no workspace box.
    """
    if machine.workspace is None:
        raise ConfigError(f"machine '{machine.name}' has no workspace box to draw validation poses from")
    rng = np.random.default_rng(seed)
    task = machine.workspace.center + (rng.random((count, len(machine.workspace.size))) - 0.5) * machine.workspace.size
    return poses_from_task(machine.task, task)


VALIDATION_CONDITION = 100.0
"""Largest condition number of the actuator Jacobian ``dx/da`` (m and rad) of a validation configuration.

Near a singularity (a 6R arm's stretched elbow, its wrist, its wrist centre on the base axis) a
target can be out of reach of the true or the compensated machine by the size of its errors;
a robot program keeps away from there. 100 is an elbow bent by about 0.12 rad on a UR5.
"""


def validation_configurations(kinematics: Kinematics, count: int = 200, seed: int = 20240501) -> np.ndarray:
    """``count`` random configurations (N, n_q) of a serial machine, uniform within its joint limits, away from singularities.

    A joint without limits (continuous) is drawn in ``[-pi, pi]``. Configurations whose
    actuator Jacobian has a condition number above :data:`VALIDATION_CONDITION` are drawn again.

    Raises:
        ConfigError: the machine has loop closures (its configurations are not free).
    """
    machine = kinematics.machine
    if machine.loops:
        raise ConfigError(f"machine '{machine.name}' has loop closures: its validation poses come from a workspace box, which it lacks")
    limits = [machine.joint(name).limits or (-np.pi, np.pi) for name in machine.moving_joints]
    low, high = np.array(limits).T
    rng = np.random.default_rng(seed)
    kept = np.zeros((0, len(limits)))
    while len(kept) < count:
        q = rng.uniform(low, high, (2 * count, len(limits)))
        condition = np.linalg.cond(kinematics.sensitivity(q).actuators)
        kept = np.concatenate([kept, q[condition < VALIDATION_CONDITION]])
    return kept[:count]


def validation_targets(kinematics: Kinematics, count: int = 200, seed: int = 20240501) -> Targets:
    """The validation targets: :func:`validation_poses` in the workspace box, else joint values within the limits.

    A machine without a workspace box (a serial robot from a bare URDF) is validated on the
    nominal tool poses at random joint values away from singularities
    (:func:`validation_configurations`), which are also the Newton start of the NC's inverse
    kinematics.

    A tool-axis machine (``i j k``) starts every NC's inverse kinematics at the nominal machine's
    configurations, solved once: a few Newton steps each instead of a dozen from the home.

    Raises:
        ConfigError: a parallel machine without a workspace box.
    """
    machine = kinematics.machine
    if machine.workspace is not None:
        poses = validation_poses(machine, count, seed)
        guess = kinematics.solve_inverse(poses) if has_tool_axis(machine.task) else None
        return Targets(poses, kinematics.task_coordinates(poses), guess)
    q = validation_configurations(kinematics, count, seed)
    poses = kinematics.tool_pose(q)
    return Targets(poses, kinematics.task_coordinates(poses), q)


def true_machine_errors(identification: Identification) -> np.ndarray:
    """The simulated true machine errors (n_e,).

    Raises:
        CompensationError: the experiment has measured data: the true machine is unknown.
    """
    if identification.true_values is None:
        raise CompensationError(
            "the residual after compensation needs the true machine: the experiment must simulate its readings (a 'simulation' block)",
            str(identification.experiment.path),
        )
    return identification.true_values[: identification.kinematics.n_e]


def actual_poses(nc: NcModel, poses: np.ndarray, e_true: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Where the true machine's tool goes (N, 4, 4) when the NC is told to go to ``poses``.

    ``guess`` (N, n_q): the start of the NC's inverse kinematics (default: home; for joint
    targets, the joint values).
    """
    q = nc.configurations(poses, guess)
    return machine_motion(nc.kinematics, q[:, nc.kinematics.actuated_index], e_true, guess=q)


def position_errors(nc: NcModel, poses: np.ndarray, e_true: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """``|p_actual - p_target|`` (N,) when the NC drives the true machine to ``poses``, m (``guess``: :func:`actual_poses`)."""
    return np.linalg.norm(actual_poses(nc, poses, e_true, guess)[:, :3, 3] - np.asarray(poses)[:, :3, 3], axis=1)


def pose_errors(nc: NcModel, targets: Targets, e_true: np.ndarray) -> PoseResidual:
    """The tool pose error on ``targets`` (tool poses or joint targets) when the NC drives the true machine.

    ``position = |p_actual - p_target|``, ``rotation = |log(R_actual R_target^T)|`` (a tool-axis task
    ``i j k``: the angle between the actual and the target tool axis, the rotation about it being free),
    the true machine's motion simulated exactly (:func:`actual_poses`).
    """
    actual = actual_poses(nc, targets.poses, e_true, targets.guess)
    position = np.linalg.norm(actual[:, :3, 3] - targets.poses[:, :3, 3], axis=1)
    if has_tool_axis(nc.kinematics.machine.task):
        rotation = angle_between(actual[:, :3, 2], targets.poses[:, :3, 2])
    else:
        rotation = np.linalg.norm(rotation_error(targets.poses[:, :3, :3], actual[:, :3, :3]), axis=1)
    return PoseResidual(position, rotation)


def circle_residual(
    nc: NcModel, e_true: np.ndarray, centre: np.ndarray, radius: float, u: np.ndarray, v: np.ndarray, angles: np.ndarray,
    label: str = "circle",
) -> SetupResidual:
    """An ideal ball bar's radial error with its ball at the tool point: ``|p_actual - c| - L``.

    The NC is told to move the tool point round ``c + L (cos θ u + sin θ v)`` (tool orientation
    the identity, as a translational machine's); the true machine's tool point is ``p_actual``.
    """
    angles = np.asarray(angles, dtype=float)
    targets = np.tile(np.eye(4), (len(angles), 1, 1))
    targets[:, :3, 3] = np.asarray(centre) + radius * (np.cos(angles)[:, None] * np.asarray(u) + np.sin(angles)[:, None] * np.asarray(v))
    actual = actual_poses(nc, targets, e_true)
    radial = np.linalg.norm(actual[:, :3, 3] - np.asarray(centre), axis=1) - radius
    return SetupResidual(label, angles, radial[:, None])


def _is_circle(setup: object) -> bool:
    return all(hasattr(setup, name) for name in ("table_ball", "radius", "u", "v", "angles"))


def circle_residuals(nc: NcModel, identification: Identification, e_true: np.ndarray) -> dict[str, SetupResidual]:
    """:func:`circle_residual` on every circle set-up of the experiment (same centre, radius, plane, samples)."""
    result: dict[str, SetupResidual] = {}
    for entry in identification.experiment.setups:
        setup = entry.setup
        if _is_circle(setup):
            label = f"{entry.instrument_label}/{setup.label}"
            with _naming(f"set-up '{label}': ", ""):
                result[label] = circle_residual(nc, e_true, np.array(setup.table_ball), setup.radius, np.array(setup.u), np.array(setup.v),
                                                setup.angles(), label)
    return result


def setup_residuals(nc: NcModel, identification: Identification, e_true: np.ndarray) -> dict[str, SetupResidual]:
    """The residual readings of every set-up of the experiment, as it defines them, with an ideal instrument (zero instrument ES)."""
    result: dict[str, SetupResidual] = {}
    for entry, setup_model in zip(identification.experiment.setups, identification.model.setups):
        poses = setup_model.poses
        with _naming(f"set-up '{entry.instrument_label}/{setup_model.setup.label}': ", ""):
            actual = actual_poses(nc, poses, e_true, guess=setup_model.commands)  # the nominal configurations
        instrument, setup = setup_model.instrument, setup_model.setup
        zero = np.zeros(len(setup_model.errors))
        values = instrument.evaluate(setup, actual, zero) - instrument.evaluate(setup, poses, zero)
        angles = setup.angles() if hasattr(setup, "angles") else np.arange(setup.samples, dtype=float)
        label = f"{entry.instrument_label}/{setup.label}"
        result[label] = SetupResidual(label, np.asarray(angles, dtype=float), values)
    return result


def compare_strategies(
    identification: Identification, strategies: Sequence[str] = STRATEGIES, extra: Sequence[str] | None = None,
    validation: int = 200, seed: int = 20240501, free_instrument_errors: bool = False, targets: Targets | None = None,
    shrink: bool = True,
) -> list[StrategyResidual]:
    """Each strategy's residual on the experiment's circles and set-ups, on random validation poses, and on ``targets``.

    The true machine is the experiment's simulated one; the validation poses are drawn
    uniformly in the workspace, or within the joint limits of a serial machine without a
    workspace box (:func:`validation_targets`; none is an identification pose).

    Args:
        identification: the full identification of a simulated experiment.
        strategies: which strategies to compare.
        extra: C's extra ES (default :func:`kincal.compensation.strategies.default_extra`).
        validation: the number of validation poses.
        seed: their random seed.
        free_instrument_errors: B refits the instrument ES too (see :func:`kincal.compensation.strategies.identify_nc_subset`).
        targets: the caller's own targets (a trajectory's :meth:`~kincal.compensation.trajectory_files.Trajectory.targets`),
            whose tool pose error is reported too.
        shrink: the strategies write the posterior mean of their fit (default), else its raw
            values (:func:`kincal.compensation.strategies.written_values`). The prediction
            always uses the full identification's posterior.

    A machine with no ``nc: true`` ES (an NC with no kinematic parameters) has no A or B: they are
    left out (none and C remain, C being volumetric compensation).

    Raises:
        CompensationError: measured data (no true machine), or a bad strategy or extra ES.
    """
    e_true = true_machine_errors(identification)
    checks = validation_targets(identification.kinematics, validation, seed)
    if not any(p.nc for p in identification.experiment.machine.parameters):  # A and B are the nominal NC: nothing to hold
        strategies = [s for s in strategies if s not in ("A", "B")]
    posterior, eij = posterior_of(identification), validation_eij(identification.kinematics, checks)
    results = []
    for strategy in strategies:
        if strategy == "B":
            compensation = strategy_b(identification, identify_nc_subset(identification, free_instrument_errors), shrink)
        else:
            compensation = compensate(identification, strategy, extra if strategy == "C" else None, shrink)
        nc = NcModel(identification.kinematics, compensation)
        where = str(identification.experiment.path)
        with _naming(f"strategy {compensation.label}: ", where):
            circles = circle_residuals(nc, identification, e_true)
            setups = setup_residuals(nc, identification, e_true)
        with _naming(f"strategy {compensation.label}: validation poses (drawn in the workspace of machine '{compensation.machine.name}'): ",
                     str(compensation.machine.source)):
            validation_errors = position_errors(nc, checks.poses, e_true, checks.guess)
        with _naming(f"strategy {compensation.label}: trajectory: ", ""):
            on_targets = pose_errors(nc, targets, e_true) if targets is not None else None
        results.append(StrategyResidual(compensation, circles, setups, validation_errors, on_targets,
                                        expected_residual(posterior, compensation, eij)))
    return results


@contextmanager
def _naming(prefix: str, where: str) -> Iterator[None]:
    """Re-raise a :class:`PoseError` with ``prefix`` (the strategy, and what was being driven) and ``where`` (its file) in its message."""
    try:
        yield
    except PoseError as exc:
        raise type(exc)(f"{prefix}{exc.message}", exc.pose, exc.sample, where or exc.where) from exc
