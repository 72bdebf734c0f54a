"""Trajectories and compensated commands: the CSV files ``kincal compensate`` reads and writes.

- **Trajectory** (CSV, input), in one of two forms, told apart by the header:

  - *tool poses*: columns the machine's task coordinates (``x,y,z`` in m, ``rx,ry,rz``
    rotation-vector components in rad, or the tool axis ``i,j,k``, unitless, normalised when read);
  - *joint targets*: columns exactly the machine's actuated joints (URDF names; m for a
    prismatic joint, rad for a revolute one), what a robot program means by "go to these joint
    values". The target is the pose the *nominal* kinematics promises there,
    ``x = T(FK(a; 0); 0)``, and the joint values are the Newton start of the compensated NC's
    inverse kinematics (a serial arm's IK from its stretched home is fragile).

  Optionally ``sample`` (0, 1, ...); ``#`` comments, of which a ``units`` comment
  (``# units: x=m, elbow_joint=rad``) must give each column its SI unit.
- **Commands** (CSV, output): ``sample``, the target's task coordinates, the actuator
  commands (one column per actuated joint, m or rad) and the correction ``d_<task>`` (of a tool
  axis: ``d_θ × a``, the change of the target axis). A command
  file is itself a valid trajectory of tool poses, and compensating it again gives the same
  commands (its ``d_`` columns are ignored; a serial machine's inverse kinematics starts at its
  commands, which keeps the branch). It is written whole or not at all, never over
  a file kincal did not write (:mod:`kincal.files.output_files`).

The formats are documented in ``docs/compensation.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kincal.compensation.strategies import Compensation
from kincal.errors import CompensationError, MeasurementFileError
from kincal.files.csv_table import CsvTable, read_csv_table
from kincal.files.output_files import exact_number, write_output
from kincal.model.kinematics import TASK_INDEX, Kinematics
from kincal.model.machine import Machine
from kincal.model.task_poses import poses_from_task
from kincal.model.tool_axis import TOOL_AXIS, has_tool_axis

COMMANDS_MARKER = "# kincal compensated commands"
TRAJECTORY_FORMS = ("task", "joint")
"""``task``: one tool pose per row; ``joint``: one set of actuated joint values per row."""


@dataclass(frozen=True)
class Targets:
    """What the NC is told to reach: tool poses in the base frame, and where Newton starts.

    Attributes:
        poses: (N, 4, 4) target tool poses.
        task: (N, n_task) their task coordinates, SI.
        guess: (N, n_q) start configurations of the NC's inverse kinematics, or None (the
            machine's home).
    """

    poses: np.ndarray
    task: np.ndarray
    guess: np.ndarray | None = None


@dataclass(frozen=True)
class Trajectory:
    """The rows of a trajectory CSV: tool poses, or joint targets.

    Attributes:
        path: the file.
        task: (N, n_task) the task coordinates of each row, SI (the tool-pose form), or None.
        lines: the file line of each row (for error messages).
        joints: (N, n_a) the actuated joint values of each row, in the machine's ``actuated``
            order, m or rad (the joint-target form), or None.
        commands: (N, n_a) the actuator commands a tool-pose trajectory carries beside its
            targets (a command file read back), or None.
        warnings: messages for the user (joint targets outside their URDF limits).
    """

    path: Path
    task: np.ndarray | None
    lines: tuple[int, ...]
    joints: np.ndarray | None = None
    commands: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    @property
    def form(self) -> str:
        """``task`` or ``joint`` (:data:`TRAJECTORY_FORMS`)."""
        return "joint" if self.joints is not None else "task"

    def poses(self, machine: Machine) -> np.ndarray:
        """The target tool poses (N, 4, 4) of a tool-pose trajectory.

        Raises:
            CompensationError: a joint-target trajectory (its poses need the kinematics: :meth:`targets`).
        """
        if self.task is None:
            raise CompensationError("the poses of a joint-target trajectory are the nominal kinematics': use targets(kinematics)", str(self.path))
        return poses_from_task(machine.task, self.task)

    def targets(self, kinematics: Kinematics) -> Targets:
        """The target tool poses and the Newton start of the NC's inverse kinematics.

        Tool poses: as written, start at home; a machine without passive joints (a serial
        robot) starts at the :attr:`commands` the file carries, if any, so that a command file
        read back stays on its branch. Joint targets ``a``: the nominal machine's configuration
        ``q = FK(a; 0)`` (loop closures solved; a serial machine's is ``a``), its tool pose
        ``x = T(q; 0)``, and ``q`` as the start.

        Raises:
            ConvergenceError, SingularPoseError: the nominal forward kinematics of a row fails
                (a parallel machine; the sample is named).
        """
        if self.joints is None:
            poses = self.poses(kinematics.machine)
            serial = len(kinematics.actuated_index) == kinematics.n_q
            guess = self.commands if serial and self.commands is not None else None
            return Targets(poses, np.array(self.task, dtype=float), guess)
        q = kinematics.solve_forward(self.joints)
        poses = kinematics.tool_pose(q)
        return Targets(poses, kinematics.task_coordinates(poses), q)

    def where(self, sample: int | None) -> str:
        """``file:line`` of a sample (the file alone when unknown)."""
        if sample is None or not 0 <= sample < len(self.lines):
            return str(self.path)
        return f"{self.path}:{self.lines[sample]}"


def command_columns(machine: Machine) -> tuple[str, ...]:
    """The columns a command file adds to a trajectory: the actuated joints, then ``d_<task>``."""
    return (*machine.actuated, *(f"d_{c}" for c in machine.task))


def column_units(machine: Machine) -> dict[str, str]:
    """The SI unit of every column a trajectory or command file may have (``m``, ``rad``, or ``1`` for a tool axis ``i j k``)."""
    task = {c: ("rad" if c.startswith("r") else "1" if c in TOOL_AXIS else "m") for c in machine.task}
    joints = {j.name: ("m" if j.type == "prismatic" else "rad") for j in machine.joints if j.name in machine.actuated}
    return {**task, **joints, **{f"d_{c}": unit for c, unit in task.items()}}


def trajectory_forms_text(machine: Machine) -> str:
    """Both accepted headers, for messages: ``x,y,z (tool poses, m) or a,b,c (joint targets, m/rad), and optionally sample``."""
    units = column_units(machine)
    task_units = "/".join(dict.fromkeys(units[c] for c in machine.task))
    joint_units = "/".join(dict.fromkeys(units[a] for a in machine.actuated))
    return (
        f"{','.join(machine.task)} (tool poses, {task_units}) or {','.join(machine.actuated)} (joint targets, {joint_units}), "
        "and optionally sample"
    )


def read_trajectory(path: Path, machine: Machine) -> Trajectory:
    """Read a trajectory CSV: tool poses or joint targets (see the module docstring).

    The form is the header's: every task coordinate present (a command file carries the
    actuator columns too, kept as :attr:`Trajectory.commands`, and the ``d_`` columns, which are
    ignored), or no task coordinate and exactly the actuated joints. When a joint is named like
    a task coordinate, the tool-pose form wins.

    Raises:
        MeasurementFileError: naming the file and line, and listing both forms: unreadable file,
            no header, a missing, unknown or repeated column, task and joint columns mixed, a
            ``units`` comment with a unit that is not the column's SI one, a row with the wrong
            number of fields, a non-numeric or non-finite value, samples out of order, or no
            rows. Joint targets outside their URDF limits are :attr:`Trajectory.warnings`.
    """
    task, joints = list(machine.task), list(machine.actuated)
    forms = trajectory_forms_text(machine)
    table = read_csv_table(path, "trajectory", forms)
    _check_units(table, column_units(machine))
    columns = [c for c in table.header if c != "sample"]
    given_task = [c for c in columns if c in task]
    given_joints = [c for c in columns if c in joints]
    joint_form = not given_task and bool(given_joints)
    if given_task and given_joints and not set(task) <= set(given_task):
        raise MeasurementFileError(
            f"the header mixes task coordinates ({','.join(given_task)}) and joint names ({','.join(given_joints)}); expected: {forms}",
            table.where(),
        )
    if joint_form:
        table.check_columns(joints, ["sample"], forms)
    else:
        table.check_columns(task, ["sample", *command_columns(machine)], forms)
    table.check_sample_column()
    if not table.rows:
        raise MeasurementFileError("the trajectory has no rows", str(table.path))
    names = joints if joint_form else task
    values = np.array([[table.number(row, name) for name in names] for row in range(len(table.rows))])
    if not joint_form:
        commands = None
        if set(joints) <= set(table.header):
            commands = np.array([[table.number(row, name) for name in joints] for row in range(len(table.rows))])
        return Trajectory(table.path, values, table.lines, commands=commands)
    return Trajectory(table.path, None, table.lines, values, warnings=_limit_warnings(table, machine, values))


def _check_units(table: CsvTable, units: dict[str, str]) -> None:
    """A ``# units: column=unit, ...`` comment gives every listed column of the file its SI unit."""
    for line, comment in table.comments:
        key, _, value = comment.partition(":")
        if key.strip() != "units":
            continue
        for item in value.split(","):
            column, _, unit = (part.strip() for part in item.partition("="))
            if column in table.header and column in units and unit != units[column]:
                raise MeasurementFileError(f"column '{column}': unit '{unit}' given, values must be SI ({units[column]})", f"{table.path}:{line}")


def _limit_warnings(table: CsvTable, machine: Machine, values: np.ndarray) -> tuple[str, ...]:
    """A warning per joint with targets outside its URDF limits (recorded postures overshoot them by a hair)."""
    warnings = []
    for k, name in enumerate(machine.actuated):
        limits = machine.joint(name).limits
        if limits is None:
            continue
        outside = np.flatnonzero((values[:, k] < limits[0]) | (values[:, k] > limits[1]))
        if len(outside):
            lines = ", ".join(str(table.lines[r]) for r in outside[:5]) + (", ..." if len(outside) > 5 else "")
            warnings.append(
                f"{table.path}: joint '{name}' is outside its URDF limits [{limits[0]:.6g}, {limits[1]:.6g}] on "
                f"{len(outside)} row(s): line(s) {lines}"
            )
    return tuple(warnings)


def commands_text(
    trajectory: Trajectory, compensation: Compensation, commands: np.ndarray, corrections: np.ndarray, nc_file: str = "",
    targets: Targets | None = None,
) -> str:
    """The command CSV text (see the module docstring).

    Args:
        trajectory: the trajectory read.
        compensation: the compensation the NC used.
        commands: (N, n_a) actuator commands.
        corrections: (N, 6) the correction ``d`` (twist, base frame) of each row.
        nc_file: the NC parameter file written alongside, if any.
        targets: the trajectory's :meth:`Trajectory.targets` (required for joint targets, whose
            tool poses are the nominal kinematics').

    Raises:
        CompensationError: joint targets without their ``targets``.
    """
    machine = compensation.machine
    if targets is None and trajectory.task is None:
        raise CompensationError("the command file of a joint-target trajectory needs its targets (Trajectory.targets)", str(trajectory.path))
    task = trajectory.task if targets is None else targets.task
    header = ["sample", *machine.task, *command_columns(machine)]
    units = column_units(machine)
    extra = ", ".join(compensation.extra_names)
    strategy = f" (extended inverse kinematics for {extra})" if extra else (" (no error source outside the NC model: as A)" if compensation.strategy == "C" else "")
    source = (
        f"# trajectory: {trajectory.path.name} (joint targets: the target is the nominal tool pose at those joint values)"
        if trajectory.form == "joint" else f"# trajectory: {trajectory.path.name}"
    )
    lines = [
        COMMANDS_MARKER,
        f"# machine: {machine.name}",
        f"# strategy: {compensation.strategy}{strategy}",
        *([f"# nc parameters: {nc_file}"] if nc_file else []),
        source,
        "# columns: the target tool pose, the actuator commands, the correction d the NC removed from the target (0 unless strategy C)",
        "# units: " + ", ".join(f"{name}={units[name]}" for name in header[1:]),
        ",".join(header),
    ]
    if has_tool_axis(machine.task):  # the tool axis's correction: the change d_θ × a of the target axis a (unitless)
        axes = poses_from_task(machine.task, task)[:, :3, 2]
        full = np.concatenate([corrections[:, :3], np.cross(corrections[:, 3:], axes)], axis=1)
        shown = full[:, [("x", "y", "z", *TOOL_AXIS).index(c) for c in machine.task]]
    else:
        shown = corrections[:, [TASK_INDEX[c] for c in machine.task]]
    for k, (target, command, d) in enumerate(zip(task, commands, shown)):
        lines.append(",".join([str(k), *(exact_number(v) for v in (*target, *command, *d))]))
    return "\n".join(lines) + "\n"


def write_commands(path: Path, text: str) -> None:
    """Write a command CSV (:func:`commands_text`) atomically."""
    write_output(Path(path), text, COMMANDS_MARKER, error=CompensationError)
