"""What the NC is given after compensation: its parameter file and strategy C's correction table.

Both are written whole or not at all, and never over a file that kincal did not write (its
marker line is missing; :mod:`kincal.files.output_files`). The formats are documented in
``docs/compensation.md``; in short:

- **NC parameters** (YAML, ``kincal_nc_parameters: 1``): the strategy, every ``nc: true``
  parameter of the machine with its index, SI unit and value, and for strategy C the extra
  error sources of the extended inverse kinematics. :func:`read_nc_parameters` reads it back
  into a :class:`~kincal.compensation.strategies.Compensation`, checking every name against the machine.
- **Correction table** (CSV): strategy C's correction ``d`` on a grid of the workspace,
  columns ``<task>`` (the node) then ``d_<task>`` (m, rad); the NC aims at ``x - d``.

The trajectory and command CSV are :mod:`kincal.compensation.trajectory_files`'s, the calibrated machine
:mod:`kincal.compensation.calibrated_machine`'s.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from kincal.compensation.strategies import STRATEGIES, STRATEGY_MEANING, Compensation, CorrectionTable, resolve_extra
from kincal.errors import CompensationError, ConfigError, UnknownNameError
from kincal.files.output_files import exact_number, write_output, yaml_scalar
from kincal.model.machine import Machine, load_yaml

NC_MARKER = "# kincal NC parameters"
TABLE_MARKER = "# kincal correction table"
NC_KEYS = ("kincal_nc_parameters", "machine", "strategy", "meaning", "source", "units", "parameters", "extended")
NC_PARAMETER_KEYS = ("name", "index", "unit", "value", "meaning")
EXTENDED_KEYS = ("correction", "error_sources", "table")
Output = tuple[Path, str | bytes, str | None]
"""A file to write: ``(path, content, marker)``; ``marker`` None: no overwrite check (a PNG)."""
CORRECTION_TEXT = (
    "d = EIJ_extra(q) * e_extra at q = IK_nc(x); the NC aims at p - d_p, exp(-[d_rot]x) R "
    "(task coordinates only)"
)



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
        "# Format: docs/compensation.md. Read back with kincal.compensation.nc_parameters.read_nc_parameters.",
        "kincal_nc_parameters: 1",
        f"machine: {yaml_scalar(machine.name)}",
        f"strategy: {yaml_scalar(compensation.strategy)}",
        f"meaning: {yaml_scalar(STRATEGY_MEANING[compensation.strategy])}",
    ]
    if source:
        lines.append(f"source: {yaml_scalar(source)}")
    listed = "[]" if not any(p.nc for p in machine.parameters) else ""  # an NC with no kinematic parameters (volumetric C)
    lines += ["units: SI", f"parameters: {listed:<14}# every nc: true parameter of the machine"]
    for i, p in enumerate(machine.parameters):
        if p.nc:
            lines.append(
                f"  - {{name: {yaml_scalar(p.name)}, index: {p.index}, unit: {p.unit}, value: {exact_number(compensation.nc_values[i])}}}"
            )
            lines += _shrinkage_comment(compensation, i)
    if compensation.extra:
        lines += [
            "extended:                  # strategy C: the extended inverse kinematics",
            f"  correction: {yaml_scalar(CORRECTION_TEXT)}",
            "  error_sources:",
        ]
        for i in compensation.extra:
            p = machine.parameters[i]
            lines.append(
                f"    - {{name: {yaml_scalar(p.name)}, index: {p.index}, unit: {p.unit}, value: {exact_number(compensation.extra_values[i])}}}"
            )
            lines += _shrinkage_comment(compensation, i, "    ")
        if table:
            lines.append(f"  table: {yaml_scalar(table)}")
    return "\n".join(lines) + "\n"


def _shrinkage_comment(compensation: Compensation, column: int, indent: str = "  ") -> list[str]:
    """``# identified -2.88e-05 ± 3.19e-05 m: left out: ...`` under a parameter that the fit estimated (docs/compensation.md)."""
    entry = compensation.shrinkage.entry(column) if compensation.shrinkage is not None else None
    if entry is None:
        return []
    unit = compensation.machine.parameters[column].unit
    return [f"{indent}  # identified {entry.raw:.6g} ± {entry.sigma:.3g} {unit}: {entry.reason}"]


def write_nc_parameters(path: Path, compensation: Compensation, source: str = "", table: str | None = None) -> None:
    """Write :func:`nc_parameters_text` atomically (never over a file kincal did not write)."""
    write_output(Path(path), nc_parameters_text(compensation, source, table), NC_MARKER, error=CompensationError)


def earlier_spelling(unit: str) -> str:
    """How kincal 0.1.0 wrote a unit ``U/U^k`` (k >= 2): reduced to ``1/U^(k-1)`` (``m/m^2`` was ``1/m``); others as they are."""
    numerator, _, denominator = unit.partition("/")
    base, _, power = denominator.partition("^")
    if numerator == base and power.isdigit() and int(power) >= 2:
        return f"1/{base}" if int(power) == 2 else f"1/{base}^{int(power) - 1}"
    return unit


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
    if "unit" in entry and entry["unit"] not in (parameter.unit, earlier_spelling(parameter.unit)):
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
        "# extra: " + ", ".join(f"{machine.parameters[i].name}={exact_number(compensation.extra_values[i])}" for i in compensation.extra),
        f"# grid: {' x '.join(str(len(a)) for a in table.axes)} nodes over the workspace, the last column varies fastest",
        f"# correction: {CORRECTION_TEXT}",
        "# units: " + ", ".join(f"{name}={units[name.removeprefix('d_')]}" for name in header),
        ",".join(header),
    ]
    values = table.values.reshape(-1, len(table.task))
    for node, d in zip(table.nodes, values):
        lines.append(",".join(exact_number(v) for v in (*node, *d)))
    return "\n".join(lines) + "\n"


def write_correction_table(path: Path, table: CorrectionTable, compensation: Compensation) -> None:
    """Write :func:`correction_table_text` atomically."""
    write_output(Path(path), correction_table_text(table, compensation), TABLE_MARKER, error=CompensationError)
