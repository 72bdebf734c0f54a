"""What :func:`kincal.calibrate` accepts besides files: URDF text, joint and reading arrays, a DataFrame.

The identification reads files (the experiment names its URDF and its postures CSV), so an
input that is not a file of the user's becomes one in a private temporary folder (removed when
the process ends), written exactly (``repr`` of every float):

- the robot (:func:`robot_file`): URDF text, or a URDF that carries kincal's frames (they are
  removed, :func:`kincal.serial.frames.strip_frames`, and re-estimated);
- the postures (:func:`postures_file`): joint values as an ``(N, n)`` array (columns in the
  order of the chain's joints, or named by ``joint_names``), a mapping ``name -> (N,)``
  column, or a table with ``.columns`` and ``.to_numpy()`` (a pandas DataFrame; pandas is not
  needed); readings as ``(N, 3)`` positions or ``(N, 7)`` poses ``x, y, z, qx, qy, qz, qw``,
  or the ``x, y, z[, qx, qy, qz, qw]`` columns of the joints' table.

:func:`kincal.serial.outputs.write_outputs` copies these files into ``OUT/inputs/`` so that
``OUT/experiment.yaml`` stays runnable.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kincal.errors import ConfigError, MachineDefinitionError
from kincal.files.joint_csv import POSITION_COLUMNS, QUATERNION_COLUMNS
from kincal.serial.frames import output_names, strip_frames

READING_COLUMNS = (*POSITION_COLUMNS, *QUATERNION_COLUMNS)
POSTURES_MARKER = "# written by kincal: the postures and readings kincal.calibrate was given"
"""The first line of a postures CSV kincal wrote from arrays (:mod:`kincal.files.output_files`)."""
_FOLDERS: list[Path] = []


def temporary_folder() -> Path:
    """A new private folder for this process's input files, removed at exit."""
    folder = Path(tempfile.mkdtemp(prefix="kincal-inputs-"))
    if not _FOLDERS:
        atexit.register(lambda: [shutil.rmtree(f, ignore_errors=True) for f in _FOLDERS])
    _FOLDERS.append(folder)
    return folder


def is_temporary(path: Path) -> bool:
    """Whether ``path`` is one of the files this module wrote."""
    return any(Path(path).resolve().is_relative_to(folder.resolve()) for folder in _FOLDERS)


def is_urdf_text(value: object) -> bool:
    """Whether a ``urdf`` argument is URDF text (a string starting with ``<``) rather than a path."""
    return isinstance(value, str) and value.lstrip().startswith("<")


def robot_file(urdf: str | Path) -> tuple[Path, tuple[str, ...]]:
    """The URDF file to load for ``urdf`` (a path, or URDF text), and kincal's frames removed from it.

    The user's own file when it is a path without kincal's frames; else a temporary copy without
    them, named like the original without ``_with_frames`` (or ``<robot name>.urdf`` for text).

    Raises:
        MachineDefinitionError: not a URDF file or text, or a link named like kincal's frames.
    """
    if is_urdf_text(urdf):
        text, where = str(urdf), "the URDF text"
        try:
            name = ET.fromstring(text).get("name") or "robot"
        except ET.ParseError as exc:
            raise MachineDefinitionError(f"not a readable URDF: not XML ({exc})", where) from exc
        file_name = f"{name}.urdf"
    else:
        path = Path(urdf)
        if path.suffix.lower() != ".urdf":
            raise MachineDefinitionError("expected a URDF file (*.urdf) or URDF text", str(path))
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise MachineDefinitionError("URDF file not found" if isinstance(exc, FileNotFoundError) else f"cannot read the URDF: {exc}", str(path)) from exc
        where, file_name = str(path), output_names(path.name)[0]
    stripped, removed = strip_frames(text, where)
    if not removed and not is_urdf_text(urdf):
        return Path(urdf), ()
    target = temporary_folder() / file_name
    target.write_text(stripped, encoding="utf-8")
    return target, removed


def _table(value: Any) -> tuple[list[str], np.ndarray] | None:
    """Column names and values of a DataFrame-like object (``.columns``, ``.to_numpy()``), or None."""
    if hasattr(value, "columns") and hasattr(value, "to_numpy"):
        return [str(c) for c in value.columns], np.asarray(value.to_numpy(), dtype=float)
    return None


def _matrix(value: Any, what: str) -> np.ndarray:
    try:
        matrix = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"expected an array of numbers, got {type(value).__name__}", what) from exc
    if matrix.ndim == 1:
        matrix = matrix[:, None]
    if matrix.ndim != 2:
        raise ConfigError(f"expected an (N, columns) array, got shape {matrix.shape}", what)
    return matrix


def posture_columns(joints: Any, readings: Any, chain: Sequence[str], joint_names: Sequence[str] | None) -> tuple[list[str], np.ndarray]:
    """The CSV columns (joint names, then ``x, y, z[, qx, qy, qz, qw]``) and the values (N, columns) of array inputs.

    Raises:
        ConfigError: shapes or names that do not fit (``joints``/``readings`` named).
    """
    table = _table(joints)
    if table is not None:
        names, values = table
    elif isinstance(joints, Mapping):
        names = [str(n) for n in joints]
        columns = [np.asarray(joints[n], dtype=float).reshape(-1) for n in joints]
        if len({c.size for c in columns}) > 1:
            raise ConfigError("every joint column needs the same number of rows", "joints")
        values = np.stack(columns, axis=1) if columns else np.zeros((0, 0))
    else:
        values = _matrix(joints, "joints")
        names = list(joint_names) if joint_names is not None else list(chain)
        if len(names) != values.shape[1]:
            source = "joint_names" if joint_names is not None else f"the chain's joints ({', '.join(chain)})"
            raise ConfigError(f"joints has {values.shape[1]} column(s) but {source} name {len(names)}; "
                              "give joint_names=[...] or a mapping name -> column", "joints")
    if readings is None:
        present = [c for c in names if c in READING_COLUMNS]
        if not present:
            raise ConfigError("no readings: give readings=(N, 3) positions or (N, 7) poses, or x, y, z[, qx, qy, qz, qw] columns", "readings")
        return names, values
    reading_table = _table(readings)
    if reading_table is not None:
        reading_names, reading_values = reading_table
    else:
        reading_values = _matrix(readings, "readings")
        if reading_values.shape[1] not in (3, 7):
            raise ConfigError(f"expected (N, 3) positions x, y, z or (N, 7) poses x, y, z, qx, qy, qz, qw; got {reading_values.shape[1]} columns", "readings")
        reading_names = list(READING_COLUMNS[: reading_values.shape[1]])
    if reading_values.shape[0] != values.shape[0]:
        raise ConfigError(f"joints has {values.shape[0]} rows and readings {reading_values.shape[0]}; give one reading per posture", "readings")
    return [*names, *reading_names], np.hstack([values, reading_values])


def postures_file(joints: Any, readings: Any, chain: Sequence[str], joint_names: Sequence[str] | None = None,
                  folder: Path | None = None, name: str = "postures.csv") -> Path:
    """``joints`` as a joint + measurement CSV path: the path itself, or a temporary CSV of the arrays (the module docstring)."""
    if isinstance(joints, (str, Path)) and readings is None:
        return Path(joints)
    names, values = posture_columns(joints, readings, chain, joint_names)
    path = (folder or temporary_folder()) / name
    path.write_text(postures_text(names, values), encoding="utf-8")
    return path


def postures_text(names: Sequence[str], values: np.ndarray) -> str:
    """A joint + measurement CSV of columns ``names``: :data:`POSTURES_MARKER`, the header, one exact row per posture."""
    lines = [POSTURES_MARKER, ",".join(names)]
    lines += [",".join(repr(float(v)) for v in row) for row in values]
    return "\n".join(lines) + "\n"
