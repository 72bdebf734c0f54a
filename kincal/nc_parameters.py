"""The files compensation hands over: NC parameters, correction table, commands, calibrated machine.

Every file is written whole or not at all (:mod:`kincal.atomic`: a temporary file in the
target's folder, flushed to disk, then ``os.replace``). A file that exists and
that kincal did not write (its marker line is missing) is never overwritten. The formats are
documented in ``docs/compensation.md``; in short:

- **NC parameters** (YAML, ``kincal_nc_parameters: 1``): the strategy, every ``nc: true``
  parameter of the machine with its index, SI unit and value, and for strategy C the extra
  error sources of the extended inverse kinematics. :func:`read_nc_parameters` reads it back
  into a :class:`~kincal.compensation.Compensation`, checking every name against the machine.
- **Correction table** (CSV): strategy C's correction ``d`` on a grid of the workspace,
  columns ``<task>`` (the node) then ``d_<task>`` (m, rad); the NC aims at ``x - d``.
- **Trajectory** (CSV, input): one tool pose per row, columns the machine's task coordinates
  (``x,y,z`` in m, ``rx,ry,rz`` rotation-vector components in rad); ``#`` comments.
- **Commands** (CSV, output): ``sample``, the target's task coordinates, the actuator
  commands (one column per actuated joint, m or rad) and the correction ``d_<task>``. A command
  file is itself a valid trajectory (the extra columns are ignored), and compensating it again
  gives the same commands.
- **Calibrated machine**: the URDF with the identified constant errors folded into the joint
  origins (:func:`kincal.urdf_export.calibrated_urdf`) and a copy of the machine YAML whose
  ``urdf`` (and ``name``) point at it; kincal loads it like any machine.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kincal.atomic import write_bytes_atomic
from kincal.compensation import STRATEGIES, STRATEGY_MEANING, Compensation, CorrectionTable, resolve_extra
from kincal.csv_table import read_csv_table
from kincal.errors import CompensationError, ConfigError, MeasurementFileError, UnknownNameError
from kincal.kinematics import TASK_INDEX
from kincal.machine_description import Machine, load_yaml
from kincal.task_poses import poses_from_task

NC_MARKER = "# kincal NC parameters"
TABLE_MARKER = "# kincal correction table"
COMMANDS_MARKER = "# kincal compensated commands"
MACHINE_MARKER = "# kincal calibrated machine"
URDF_MARKER = "<!-- kincal calibrated machine -->"
NC_KEYS = ("kincal_nc_parameters", "machine", "strategy", "meaning", "source", "units", "parameters", "extended")
NC_PARAMETER_KEYS = ("name", "index", "unit", "value", "meaning")
EXTENDED_KEYS = ("correction", "error_sources", "table")
Output = tuple[Path, str | bytes, str | None]
"""A file to write: ``(path, content, marker)``; ``marker`` None: no overwrite check (a PNG)."""
CORRECTION_TEXT = (
    "d = EIJ_extra(q) * e_extra at q = IK_nc(x); the NC aims at p - d_p, exp(-[d_rot]x) R "
    "(task coordinates only)"
)


# ----------------------------------------------------------------------------------- writing files


def check_writable(path: Path, marker: str) -> None:
    """Refuse a target that exists and that kincal did not write (``marker`` not in its first two lines).

    Raises:
        CompensationError: the file would be overwritten.
    """
    path = Path(path)
    if path.is_dir():
        raise CompensationError("is a folder, expected a file name", str(path))
    if not path.exists():
        return
    with path.open(encoding="utf-8", errors="replace") as stream:
        head = [stream.readline().rstrip("\r\n") for _ in range(2)]
    if marker not in head:
        raise CompensationError(f"refusing to overwrite a file kincal did not write (no '{marker}' line); choose another name", str(path))


def write_atomic(path: Path, text: str | bytes, marker: str | None = None) -> None:
    """Write ``text`` to ``path`` whole or not at all (:mod:`kincal.atomic`), never into a missing folder.

    Args:
        path: the target; its folder must exist.
        text: the content (``str``: UTF-8; ``bytes``: as they are).
        marker: if given, an existing target must contain it in its first two lines
            (:func:`check_writable`).

    Raises:
        CompensationError: the folder does not exist, or the target is a file kincal did not write.
    """
    path = Path(path)
    if marker is not None:
        check_writable(path, marker)
    if not path.parent.is_dir():
        raise CompensationError("the folder does not exist", str(path.parent))
    write_bytes_atomic(path, text.encode("utf-8") if isinstance(text, str) else text)


def _number(value: float) -> str:
    return repr(float(value))


# ----------------------------------------------------------------------------------- NC parameter file


def nc_parameters_text(compensation: Compensation, source: str = "", table: str | None = None) -> str:
    """The NC parameter file (YAML) of a compensation.

    Args:
        compensation: the compensation.
        source: where the values come from (the experiment file), for the reader.
        table: the correction table's file name (strategy C), if one is written.
    """
    machine = compensation.machine
    lines = [
        NC_MARKER,
        f"# The NC's kinematic parameters of machine '{machine.name}' after compensation strategy {compensation.strategy}:",
        f"# {STRATEGY_MEANING[compensation.strategy]}.",
        "# Values are SI (m, rad), deviations from the nominal geometry, as the machine YAML defines each error source.",
        "# Format: docs/compensation.md. Read back with kincal.nc_parameters.read_nc_parameters.",
        "kincal_nc_parameters: 1",
        f"machine: {_scalar(machine.name)}",
        f"strategy: {_scalar(compensation.strategy)}",
        f"meaning: {_scalar(STRATEGY_MEANING[compensation.strategy])}",
    ]
    if source:
        lines.append(f"source: {_scalar(source)}")
    lines += ["units: SI", "parameters:                # every nc: true parameter of the machine"]
    for i, p in enumerate(machine.parameters):
        if p.nc:
            lines.append(
                f"  - {{name: {_scalar(p.name)}, index: {p.index}, unit: {p.unit}, value: {_number(compensation.nc_values[i])}}}"
            )
    if compensation.extra:
        lines += [
            "extended:                  # strategy C: the extended inverse kinematics",
            f"  correction: {_scalar(CORRECTION_TEXT)}",
            "  error_sources:",
        ]
        for i in compensation.extra:
            p = machine.parameters[i]
            lines.append(
                f"    - {{name: {_scalar(p.name)}, index: {p.index}, unit: {p.unit}, value: {_number(compensation.extra_values[i])}}}"
            )
        if table:
            lines.append(f"  table: {_scalar(table)}")
    return "\n".join(lines) + "\n"


def _scalar(text: str) -> str:
    """A YAML scalar for ``text`` (quoted when needed)."""
    return yaml.safe_dump(text, default_style=None, width=10_000).removesuffix("\n...\n").strip()


def write_nc_parameters(path: Path, compensation: Compensation, source: str = "", table: str | None = None) -> None:
    """Write :func:`nc_parameters_text` atomically (never over a file kincal did not write)."""
    write_atomic(Path(path), nc_parameters_text(compensation, source, table), NC_MARKER)


def read_nc_parameters(path: Path, machine: Machine) -> Compensation:
    """Read an NC parameter file back, checking it against the machine.

    Raises:
        ConfigError: a missing or unknown key, a wrong schema version, machine, unit or index,
            a non-finite value, or an nc parameter missing from the file.
        UnknownNameError: a parameter the machine does not have (the machine's are listed).
        CompensationError: a parameter the NC model does not contain (not ``nc: true``), or
            an extra error source that is nc.
    """
    path = Path(path)
    data = load_yaml(path)
    where = str(path)
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping with keys {', '.join(NC_KEYS)}", where)
    for key in data:
        if key not in NC_KEYS:
            raise ConfigError(f"unknown key '{key}'; accepted: {', '.join(NC_KEYS)}", f"{where}: {key}")
    if data.get("kincal_nc_parameters") != 1:
        raise ConfigError(f"unsupported schema version {data.get('kincal_nc_parameters')!r}; accepted: 1", f"{where}: kincal_nc_parameters")
    if data.get("machine") != machine.name:
        raise ConfigError(f"the file is for machine {data.get('machine')!r}, not '{machine.name}'", f"{where}: machine")
    strategy = data.get("strategy")
    if strategy not in STRATEGIES:
        raise CompensationError(f"unknown strategy {strategy!r}; available: {', '.join(STRATEGIES)}", f"{where}: strategy")
    names = list(machine.parameter_names)
    nc_values = np.zeros(len(names))
    seen: set[str] = set()
    entries = data.get("parameters")
    if not isinstance(entries, list):
        raise ConfigError("expected a list of parameters", f"{where}: parameters")
    for k, entry in enumerate(entries):
        key = f"{where}: parameters[{k}]"
        i, value = _parameter_entry(entry, key, machine)
        if not machine.parameters[i].nc:
            raise CompensationError(
                f"'{names[i]}' is not in the NC model (not 'nc: true' in the machine); the NC can only hold "
                f"{', '.join(p.name for p in machine.parameters if p.nc)}", key,
            )
        if names[i] in seen:
            raise ConfigError(f"parameter '{names[i]}' is listed twice", key)
        seen.add(names[i])
        nc_values[i] = value
    missing = [p.name for p in machine.parameters if p.nc and p.name not in seen]
    if missing:
        raise ConfigError(f"missing nc parameter '{missing[0]}'; the file must list every nc parameter of the machine", f"{where}: parameters")
    extra: list[int] = []
    extra_values = np.zeros(len(names))
    if "extended" in data:
        block = data["extended"]
        if not isinstance(block, dict) or any(k not in EXTENDED_KEYS for k in block):
            raise ConfigError(f"expected a mapping with keys {', '.join(EXTENDED_KEYS)}", f"{where}: extended")
        raw = block.get("error_sources")
        if not isinstance(raw, list) or not raw:
            raise ConfigError("expected a non-empty list of error sources", f"{where}: extended.error_sources")
        for k, entry in enumerate(raw):
            key = f"{where}: extended.error_sources[{k}]"
            i, value = _parameter_entry(entry, key, machine)
            resolve_extra(machine, [*(names[j] for j in extra), names[i]], key)
            extra.append(i)
            extra_values[i] = value
        if strategy != "C":
            raise CompensationError(f"an 'extended' block is for strategy C, the file says {strategy}", f"{where}: extended")
    return Compensation(machine, strategy, nc_values, tuple(extra), extra_values)


def _parameter_entry(entry: Any, key: str, machine: Machine) -> tuple[int, float]:
    if not isinstance(entry, dict) or any(k not in NC_PARAMETER_KEYS for k in entry):
        raise ConfigError(f"expected a mapping with keys {', '.join(NC_PARAMETER_KEYS)}", key)
    for required in ("name", "value"):
        if required not in entry:
            raise ConfigError(f"missing required key '{required}'", key)
    name = entry["name"]
    if name not in machine.parameter_names:
        raise UnknownNameError("error source", str(name), list(machine.parameter_names), key)
    i = machine.parameter_names.index(name)
    parameter = machine.parameters[i]
    if "index" in entry and entry["index"] != parameter.index:
        raise ConfigError(f"'{name}' has index {parameter.index} in the machine, the file says {entry['index']!r}", f"{key}.index")
    if "unit" in entry and entry["unit"] != parameter.unit:
        raise ConfigError(f"'{name}' is in {parameter.unit}, the file says {entry['unit']!r}", f"{key}.unit")
    value = entry["value"]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"expected a finite number ({parameter.unit}), got {value!r}", f"{key}.value")
    return i, float(value)


# ----------------------------------------------------------------------------------- correction table


def correction_table_text(table: CorrectionTable, compensation: Compensation) -> str:
    """The correction table as CSV text (see the module docstring)."""
    machine = compensation.machine
    units = {c: ("rad" if c.startswith("r") else "m") for c in table.task}
    header = [*table.task, *(f"d_{c}" for c in table.task)]
    lines = [
        TABLE_MARKER,
        f"# machine: {machine.name}",
        f"# strategy: {compensation.strategy}",
        "# extra: " + ", ".join(f"{machine.parameters[i].name}={_number(compensation.extra_values[i])}" for i in compensation.extra),
        f"# grid: {' x '.join(str(len(a)) for a in table.axes)} nodes over the workspace, the last column varies fastest",
        f"# correction: {CORRECTION_TEXT}",
        "# units: " + ", ".join(f"{name}={units[name.removeprefix('d_')]}" for name in header),
        ",".join(header),
    ]
    values = table.values.reshape(-1, len(table.task))
    for node, d in zip(table.nodes, values):
        lines.append(",".join(_number(v) for v in (*node, *d)))
    return "\n".join(lines) + "\n"


def write_correction_table(path: Path, table: CorrectionTable, compensation: Compensation) -> None:
    """Write :func:`correction_table_text` atomically."""
    write_atomic(Path(path), correction_table_text(table, compensation), TABLE_MARKER)


# ----------------------------------------------------------------------------------- trajectories and commands


@dataclass(frozen=True)
class Trajectory:
    """Tool poses read from a trajectory CSV.

    Attributes:
        path: the file.
        task: (N, n_task) the task coordinates of each row, SI.
        lines: the file line of each row (for error messages).
    """

    path: Path
    task: np.ndarray
    lines: tuple[int, ...]

    def poses(self, machine: Machine) -> np.ndarray:
        """The target tool poses (N, 4, 4)."""
        return poses_from_task(machine.task, self.task)

    def where(self, sample: int | None) -> str:
        """``file:line`` of a sample (the file alone when unknown)."""
        if sample is None or not 0 <= sample < len(self.lines):
            return str(self.path)
        return f"{self.path}:{self.lines[sample]}"


def command_columns(machine: Machine) -> tuple[str, ...]:
    """The columns a command file adds to a trajectory: the actuated joints, then ``d_<task>``."""
    return (*machine.actuated, *(f"d_{c}" for c in machine.task))


def read_trajectory(path: Path, machine: Machine) -> Trajectory:
    """Read a trajectory CSV (columns: the machine's task coordinates; see the module docstring).

    Raises:
        MeasurementFileError: naming the file and line: unreadable file, no header, a missing,
            unknown or repeated column, a row with the wrong number of fields, a non-numeric or
            non-finite value, samples out of order, or no rows.
    """
    task = list(machine.task)
    table = read_csv_table(path, "trajectory", ",".join(task))
    table.check_columns(task, ["sample", *command_columns(machine)], f"{','.join(task)} (and optionally sample)")
    table.check_sample_column()
    if not table.rows:
        raise MeasurementFileError("the trajectory has no rows", str(table.path))
    values = np.array([[table.number(row, name) for name in task] for row in range(len(table.rows))])
    return Trajectory(table.path, values, table.lines)


def commands_text(trajectory: Trajectory, compensation: Compensation, commands: np.ndarray, corrections: np.ndarray, nc_file: str = "") -> str:
    """The command CSV text (see the module docstring).

    Args:
        trajectory: the targets.
        compensation: the compensation the NC used.
        commands: (N, n_a) actuator commands.
        corrections: (N, 6) the correction ``d`` (twist, base frame) of each row.
        nc_file: the NC parameter file written alongside, if any.
    """
    machine = compensation.machine
    joint_units = {j.name: ("m" if j.type == "prismatic" else "rad") for j in machine.joints}
    task_units = {c: ("rad" if c.startswith("r") else "m") for c in machine.task}
    header = ["sample", *machine.task, *command_columns(machine)]
    units = [*(task_units[c] for c in machine.task), *(joint_units[a] for a in machine.actuated), *(task_units[c] for c in machine.task)]
    extra = ", ".join(compensation.extra_names)
    lines = [
        COMMANDS_MARKER,
        f"# machine: {machine.name}",
        f"# strategy: {compensation.strategy}" + (f" (extended inverse kinematics for {extra})" if extra else ""),
        *([f"# nc parameters: {nc_file}"] if nc_file else []),
        f"# trajectory: {trajectory.path.name}",
        "# columns: the target tool pose, the actuator commands, the correction d the NC removed from the target (0 unless strategy C)",
        "# units: " + ", ".join(f"{name}={unit}" for name, unit in zip(header[1:], units)),
        ",".join(header),
    ]
    rows = [TASK_INDEX[c] for c in machine.task]
    for k, (target, command, d) in enumerate(zip(trajectory.task, commands, corrections[:, rows])):
        lines.append(",".join([str(k), *(_number(v) for v in (*target, *command, *d))]))
    return "\n".join(lines) + "\n"


def write_commands(path: Path, text: str) -> None:
    """Write a command CSV (:func:`commands_text`) atomically."""
    write_atomic(Path(path), text, COMMANDS_MARKER)


# ----------------------------------------------------------------------------------- calibrated machine


def calibrated_machine_texts(machine: Machine, e: np.ndarray, name: str, note: str = "") -> dict[str, str]:
    """The files of a calibrated machine, by file name: ``NAME.urdf`` and (for a YAML machine) ``NAME.yaml``.

    The URDF is :func:`kincal.urdf_export.calibrated_urdf` with the constant errors ``e``
    folded in. The YAML is the machine's own file with ``name`` and ``urdf`` changed (its
    comments kept) and a header saying where it comes from; its error sources now describe
    deviations from the calibrated geometry.

    Raises:
        CompensationError: ``e`` has non-zero error-function coefficients (a URDF cannot hold
            them).
    """
    from kincal.urdf_export import calibrated_urdf, unfoldable_parameters

    e = np.asarray(e, dtype=float)[: len(machine.parameters)]
    unfoldable = unfoldable_parameters(machine, e)
    if unfoldable:
        raise CompensationError(
            f"error-function coefficients cannot be folded into a URDF: {', '.join(unfoldable)}; the calibrated machine is not exported"
        )
    urdf = calibrated_urdf(machine, e)
    head, _, rest = urdf.partition("\n")
    urdf = f"{head}\n{URDF_MARKER}\n{rest}" if head.startswith("<?xml") else f"{URDF_MARKER}\n{urdf}"
    files = {f"{name}.urdf": urdf}
    if machine.source.suffix.lower() in (".yaml", ".yml"):
        files[f"{name}.yaml"] = _calibrated_yaml(machine, name, f"{name}.urdf", note)
    return files


def _calibrated_yaml(machine: Machine, name: str, urdf: str, note: str) -> str:
    original = machine.source.read_text(encoding="utf-8")
    text, replaced_urdf = re.subn(r"^urdf:.*$", f"urdf: {_scalar(urdf)}", original, count=1, flags=re.MULTILINE)
    text, replaced_name = re.subn(r"^name:.*$", f"name: {_scalar(name)}", text, count=1, flags=re.MULTILINE)
    expected = dict(yaml.safe_load(original))
    expected.update(urdf=urdf, name=name)
    if not (replaced_urdf and replaced_name) or yaml.safe_load(text) != expected:
        text = yaml.safe_dump(expected, sort_keys=False)  # comments are lost, the content is exact
    header = [
        MACHINE_MARKER,
        f"# Machine '{machine.name}' ({machine.source.name}) with the identified constant errors folded into {urdf}.",
        *([f"# {note}"] if note else []),
        "# Its error sources are now deviations from the calibrated geometry.",
    ]
    return "\n".join(header) + "\n" + text


def calibrated_machine_outputs(folder: Path, machine: Machine, e: np.ndarray, name: str | None = None, note: str = "") -> list[Output]:
    """The calibrated machine's files as :data:`Output` triples for :func:`write_all` (the YAML last).

    Args:
        folder: where ``NAME.urdf`` and ``NAME.yaml`` go.
        machine: the machine.
        e: its identified error vector (SI); the machine part is used.
        name: the calibrated machine's name (default ``<machine>_calibrated``).
        note: a line for the YAML header (where the values come from).
    """
    name = name or f"{machine.name}_calibrated"
    markers = {f"{name}.urdf": URDF_MARKER, f"{name}.yaml": MACHINE_MARKER}
    return [(Path(folder) / file_name, text, markers[file_name]) for file_name, text in calibrated_machine_texts(machine, e, name, note).items()]


def write_calibrated_machine(folder: Path, machine: Machine, e: np.ndarray, name: str | None = None, note: str = "") -> Path:
    """Write the calibrated machine into ``folder`` (created if missing); returns the file kincal loads (the YAML).

    Raises:
        CompensationError: a file kincal did not write would be overwritten, or see
            :func:`calibrated_machine_texts`.
    """
    outputs = calibrated_machine_outputs(folder, machine, e, name, note)
    write_all(outputs, folders=(Path(folder),))
    return outputs[-1][0]


def write_all(outputs: Sequence[Output], folders: Sequence[Path] = ()) -> None:
    """Write several files, each atomically, once every target has been checked.

    Nothing is written if any target would overwrite a file kincal did not write or lies in
    a missing folder (other than ``folders``, which are created).
    """
    created = {Path(f).resolve() for f in folders}
    for path, _, marker in outputs:
        path = Path(path)
        if marker is not None:
            check_writable(path, marker)
        elif path.is_dir():
            raise CompensationError("is a folder, expected a file name", str(path))
        if not path.parent.is_dir() and path.parent.resolve() not in created:
            raise CompensationError("the folder does not exist", str(path.parent))
    for folder in folders:
        Path(folder).mkdir(parents=True, exist_ok=True)
    for path, content, marker in outputs:
        write_atomic(Path(path), content, marker)
