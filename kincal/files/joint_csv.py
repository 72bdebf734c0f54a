"""The joint + measurement CSV of a serial-robot calibration (``kincal calibrate``).

The format::

    # comments: lines whose first non-blank character is '#'
    torso_lift_joint,arm_1_joint,...,arm_7_joint,x,y,z
    0.237,1.2206,...,-0.5070,0.3803,0.4808,0.3359
    ...

- The header names one column per joint, by its URDF joint name, then ``x,y,z`` (the position
  of a target on the tool, in the instrument's frame) or ``x,y,z,qx,qy,qz,qw`` (a full pose:
  the target frame's orientation as a unit quaternion, scalar last). Columns may come in any
  order.
- Values are metres and radians unless the file's units are declared when it is read
  (``length_unit="mm"`` applies to ``x,y,z`` and to prismatic joints, ``angle_unit="deg"`` to
  revolute joints; quaternions have no unit). Every value must be a finite number of magnitude
  at most :data:`kincal.files.csv_table.LARGEST_VALUE` (1e9, in the file's units: no joint or
  position is larger; a value like 1e308 would overflow the registration's sums of squares).
- One row per posture. Blank lines are skipped. Errors name the file and line.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kincal.errors import MeasurementFileError, UnitError
from kincal.files.csv_table import LARGEST_VALUE
from kincal.files.units import ANGLE_UNITS, LENGTH_UNITS

POSITION_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("qx", "qy", "qz", "qw")
QUATERNION_NORM_TOLERANCE = 1e-2


@dataclass(frozen=True)
class JointMeasurements:
    """The postures and readings of one CSV file, in SI units.

    Attributes:
        path: the file.
        joint_names: the joint columns, in file order.
        joints: (N, len(joint_names)) joint values, m or rad.
        positions: (N, 3) target positions in the instrument frame, m.
        quaternions: (N, 4) unit quaternions ``(qx, qy, qz, qw)`` of the target frame, or None
            when the file has positions only.
        lines: (N,) the file line of each row (1-based), for messages.
    """

    path: Path
    joint_names: tuple[str, ...]
    joints: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray | None
    lines: np.ndarray

    @property
    def full_pose(self) -> bool:
        """Whether the rows are full poses (position and orientation)."""
        return self.quaternions is not None

    @property
    def count(self) -> int:
        """The number of postures."""
        return len(self.positions)

    def rotations(self) -> np.ndarray:
        """(N, 3, 3) rotation matrices of the quaternions (requires :attr:`full_pose`)."""
        if self.quaternions is None:
            raise ValueError("the file has positions only")
        return quaternion_matrix(self.quaternions)

    def subset(self, rows: np.ndarray) -> JointMeasurements:
        """The measurements of the given row indices (0-based) only."""
        rows = np.asarray(rows, dtype=int)
        return JointMeasurements(
            self.path, self.joint_names, self.joints[rows], self.positions[rows],
            None if self.quaternions is None else self.quaternions[rows], self.lines[rows],
        )

    def column(self, name: str) -> np.ndarray:
        """The values of one joint column."""
        return self.joints[:, self.joint_names.index(name)]


def quaternion_matrix(quaternions: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) ``(x, y, z, w)``: scipy's ``Rotation.from_quat`` (scalar last)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(quaternions, dtype=float).reshape(-1, 4)).as_matrix()


def matrix_quaternion(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) ``(x, y, z, w)``, ``w >= 0``, of rotation matrices (N, 3, 3)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(rotations, dtype=float).reshape(-1, 3, 3)).as_quat()
    return np.where(q[:, 3:4] < 0.0, -q, q)


def unit_factor(unit: str, kind: str) -> float:
    """The SI value of one ``unit`` of ``kind`` (``length`` or ``angle``).

    Raises:
        UnitError: an unknown unit (the accepted ones are listed).
    """
    table = LENGTH_UNITS if kind == "length" else ANGLE_UNITS
    if unit not in table:
        raise UnitError(f"unknown {kind} unit '{unit}'; accepted: {', '.join(table)}")
    return table[unit]


def reads_poses(path: str | Path) -> bool:
    """Whether a joint + measurement CSV holds full poses (its header has ``qw``); False if unreadable (read_joint_csv says why)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    for line in text.splitlines():
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            return "qw" in (field.strip() for field in next(csv.reader([line])))
    return False


def read_joint_csv(
    path: str | Path,
    joint_kinds: Mapping[str, str],
    required: Sequence[str] = (),
    *,
    length_unit: str = "m",
    angle_unit: str = "rad",
) -> JointMeasurements:
    """Read a joint + measurement CSV (see the module docstring).

    Args:
        path: the file.
        joint_kinds: every joint a column may name (the URDF's moving joints), mapped to the kind
            of its value: ``length`` (prismatic) or ``angle`` (revolute).
        required: the joints that must have a column (the calibrated chain's joints that are not
            fixed by an option).
        length_unit: the unit of ``x,y,z`` and of prismatic joints (``m``, ``mm``, ``um``, ...).
        angle_unit: the unit of revolute joints (``rad``, ``deg``, ``mrad``, ...).

    Raises:
        UnitError: an unknown unit.
        MeasurementFileError: naming the file and line: no header, a missing position or
            quaternion column, joint columns that are missing (``required``) or are not joints of
            the URDF (both lists are given), a duplicated column, a row with the wrong number of
            fields, a value that is not a finite number, a quaternion that is not of unit norm,
            or no data row.
    """
    path = Path(path)
    length = unit_factor(length_unit, "length")
    angle = unit_factor(angle_unit, "angle")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MeasurementFileError("measurement file not found", str(path)) from None
    except OSError as error:
        raise MeasurementFileError(f"cannot read the measurement file: {error.strerror or error}", str(path)) from error
    except UnicodeDecodeError as error:
        raise MeasurementFileError("the measurement file is not UTF-8 text", str(path)) from error
    except ValueError as error:  # a NUL byte in the name
        raise MeasurementFileError(f"cannot read the measurement file: {error}", str(path)) from error

    all_lines = text.splitlines()
    found = _plain_table(all_lines)
    if found is None:  # anything irregular: the checking reader finds it and names its line
        header, table, lines = _checked_table(all_lines, path, joint_kinds, required)
    else:
        header, header_line, table, lines = found
        _check_header(header, joint_kinds, required, f"{path}:{header_line}")
    index = {name: i for i, name in enumerate(header)}
    joint_names = tuple(name for name in header if name not in POSITION_COLUMNS + QUATERNION_COLUMNS)
    scale = np.array([length if joint_kinds[name] == "length" else angle for name in joint_names])
    joints = table[:, [index[name] for name in joint_names]] * scale
    positions = table[:, [index[c] for c in POSITION_COLUMNS]] * length
    quaternions = None
    if "qw" in index:
        quaternions = table[:, [index[c] for c in QUATERNION_COLUMNS]]
        norms = np.linalg.norm(quaternions, axis=1)
        bad = np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE
        if bad.any():
            first = int(np.argmax(bad))
            raise MeasurementFileError(
                f"the quaternion (qx, qy, qz, qw) has norm {norms[first]:.4g}, expected 1 (within {QUATERNION_NORM_TOLERANCE:g}); "
                "check the column order (scalar last)", f"{path}:{lines[first]}",
            )
        quaternions = quaternions / norms[:, None]
    return JointMeasurements(path, joint_names, joints, positions, quaternions, lines)



def _plain_table(all_lines: list[str]) -> tuple[list[str], int, np.ndarray, np.ndarray] | None:
    """The header, its line, the values (rows x columns) and the line of each row, read in bulk; None if anything is irregular.

    The bulk read takes files without quotes whose every data row has the header's number of
    fields, each a finite number within ±:data:`LARGEST_VALUE` (``float`` of the text, as the
    checking reader reads it): no Python work per row beyond splitting. Any other file is
    read by :func:`_checked_table`, which names the line at fault.
    """
    numbered = [(number, line) for number, line in enumerate(all_lines, start=1) if (stripped := line.strip()) and not stripped.startswith("#")]
    if len(numbered) < 2 or any('"' in line for _, line in numbered):
        return None
    (header_line, header_text), data = numbered[0], numbered[1:]
    header = [field.strip() for field in next(csv.reader([header_text]))]
    texts = [line for _, line in data]
    if any(line.count(",") != len(header) - 1 for line in texts):
        return None
    try:
        values = np.array(list(map(float, ",".join(texts).split(","))), dtype=float)
    except ValueError:
        return None
    if not (np.all(np.isfinite(values)) and np.all(np.abs(values) <= LARGEST_VALUE)):
        return None
    return header, header_line, values.reshape(len(texts), len(header)), np.array([number for number, _ in data], dtype=int)


def _checked_table(
    all_lines: list[str], path: Path, joint_kinds: Mapping[str, str], required: Sequence[str],
) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Row by row, every check with its ``file:line``: the header, the values (rows x columns) and the line of each row.

    Raises:
        MeasurementFileError: see :func:`read_joint_csv`.
    """
    header: list[str] | None = None
    header_line = 0
    rows: list[list[float]] = []
    lines: list[int] = []
    for number, line in enumerate(all_lines, start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = [field.strip() for field in next(csv.reader([line]))]
        where = f"{path}:{number}"
        if header is None:
            header, header_line = fields, number
            _check_header(header, joint_kinds, required, where)
            continue
        if len(fields) != len(header):
            raise MeasurementFileError(f"row has {len(fields)} fields, the header has {len(header)}", where)
        rows.append([_number(value, column, where) for value, column in zip(fields, header)])
        lines.append(number)
    if header is None:
        expected = ",".join((*required, *POSITION_COLUMNS))
        raise MeasurementFileError(f"no header row; expected joint columns then x,y,z[,qx,qy,qz,qw], e.g. {expected}", f"{path}:1")
    if not rows:
        raise MeasurementFileError("the file has a header but no data rows", f"{path}:{header_line}")
    return header, np.array(rows, dtype=float), np.array(lines, dtype=int)


def _check_header(header: list[str], joint_kinds: Mapping[str, str], required: Sequence[str], where: str) -> None:
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise MeasurementFileError(f"column '{name}' appears twice in the header", where)
        seen.add(name)
    missing_xyz = [c for c in POSITION_COLUMNS if c not in seen]
    if missing_xyz:
        raise MeasurementFileError(
            f"missing measurement column(s) {', '.join(missing_xyz)}; the header needs x,y,z (a position) or x,y,z,qx,qy,qz,qw (a pose)", where
        )
    quaternion = [c for c in QUATERNION_COLUMNS if c in seen]
    if quaternion and len(quaternion) != len(QUATERNION_COLUMNS):
        missing = [c for c in QUATERNION_COLUMNS if c not in seen]
        raise MeasurementFileError(f"a full pose needs all of qx,qy,qz,qw; missing: {', '.join(missing)}", where)
    columns = [name for name in header if name not in POSITION_COLUMNS + QUATERNION_COLUMNS]
    extra = [name for name in columns if name not in joint_kinds]
    missing = [name for name in required if name not in seen]
    if extra or missing:
        parts = []
        if missing:
            parts.append(f"missing joint column(s) {', '.join(missing)} (on the calibrated chain; give them, fix them with --fix NAME=VALUE, "
                         "or end the chain before them with --tip LINK)")
        if extra:
            parts.append(f"unexpected column(s) {', '.join(extra)} (not moving joints of the URDF)")
        raise MeasurementFileError(
            "; ".join(parts) + f"; the chain's joints are: {', '.join(required) or '(none)'}", where
        )


def _number(value: str, column: str, where: str) -> float:
    try:
        number = float(value)
    except ValueError:
        raise MeasurementFileError(f"column '{column}': {value!r} is not a number", where) from None
    if not math.isfinite(number):
        raise MeasurementFileError(f"column '{column}': {value!r} is not a finite number", where)
    if abs(number) > LARGEST_VALUE:
        raise MeasurementFileError(f"column '{column}': {value!r} is beyond ±{LARGEST_VALUE:g}, not a joint value or position", where)
    return number
