"""``kincal eij MACHINE --pose ... | --q JOINT=VALUE ...``: the extended inverse Jacobian at one tool pose or joint configuration."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import numpy as np

from kincal.commands import JIT_HELP
from kincal.commands.show import open_machine
from kincal.errors import ConfigError, UnknownNameError
from kincal.files.units import parse_quantity
from kincal.model.kinematics import Kinematics
from kincal.model.machine import Machine
from kincal.model.task_poses import poses_from_task

ROUNDING = 1e-12


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eij", help="the 6 x n extended inverse Jacobian at one tool pose or joint configuration",
        description="Print the 6 x n extended inverse Jacobian (tool twist per unit error, m and rad) at one tool pose (--pose) or joint configuration (--q); --json writes it with the configuration.")
    parser.add_argument("machine", help="a bundled machine name, or a machine YAML / URDF file")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--pose", nargs="+", type=float, metavar="V",
                       help="the tool pose in task coordinates (m; rotation-vector components in rad); a serial arm's inverse "
                            "kinematics starts from the home, then from other configurations within the joint limits")
    where.add_argument("--q", nargs="+", action="extend", metavar="JOINT=VALUE",
                       help="the actuated joints' values (m, rad, or with a unit: 30deg, 5mm), every actuated joint once; "
                            "the passive joints of a closed-loop machine follow from its forward kinematics (repeatable)")
    parser.add_argument("--tool", help="tool link, for a bare URDF")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--jit", action="store_true", default=None,
                        help=JIT_HELP)
    parser.set_defaults(func=run)


def joint_values(items: Sequence[str], machine: Machine) -> np.ndarray:
    """The actuated joint values (n_a,) in SI from ``JOINT=VALUE`` items, in the machine's ``actuated`` order.

    Raises:
        ConfigError: an item not ``JOINT=VALUE``, a joint given twice, or an actuated joint missing.
        UnknownNameError: a name that is not an actuated joint (the message lists them).
        UnitError: a value that is not a number or a quantity of the joint's kind.
    """
    values: dict[str, float] = {}
    for item in items:
        name, sep, value = (part.strip() for part in item.partition("="))
        if not sep or not name or not value:
            raise ConfigError(f"--q expects JOINT=VALUE, got {item!r}")
        if name not in machine.actuated:
            raise UnknownNameError("actuated joint", name, machine.actuated, "--q")
        if name in values:
            raise ConfigError(f"--q {name}: given twice")
        kind = "length" if machine.joint(name).type == "prismatic" else "angle"
        values[name] = parse_quantity(value, kind, f"--q {name}")
    missing = [name for name in machine.actuated if name not in values]
    if missing:
        raise ConfigError(f"--q: missing {', '.join(missing)}; give every actuated joint of {machine.name}: {', '.join(machine.actuated)}")
    return np.array([values[name] for name in machine.actuated])


def run(args: argparse.Namespace) -> int:
    machine = open_machine(args)
    kinematics = Kinematics(machine, jit=args.jit)
    if args.q is not None:
        q = kinematics.solve_forward(joint_values(args.q, machine)[None])
        pose = kinematics.task_coordinates(kinematics.tool_pose(q))[0].tolist()
        at = " ".join(f"{name}={value:g}" for name, value in zip(machine.moving_joints, q[0]) if name in machine.actuated)
    else:
        if len(args.pose) != len(machine.task):
            raise ConfigError(f"--pose needs {len(machine.task)} values ({' '.join(machine.task)}), got {len(args.pose)}")
        pose = args.pose
        q = kinematics.solve_inverse_serial(poses_from_task(machine.task, np.array([pose])))
        at = " ".join(f"{c}={v:g}" for c, v in zip(machine.task, pose))
    eij = kinematics.eij(q)[0]
    rows = ("dx", "dy", "dz", "drx", "dry", "drz")
    if args.json:
        print(json.dumps({
            "machine": machine.name, "pose": dict(zip(machine.task, pose)),
            "configuration": dict(zip(machine.moving_joints, q[0].tolist())),
            "rows": list(rows), "units": "tool translation (m) and rotation (rad) in the base frame per unit (m or rad) of each error source",
            "columns": list(machine.parameter_names), "eij": eij.tolist(),
        }, indent=1))
        return 0
    print(f"EIJ of {machine.name} at {at}: "
          f"tool translation (m) and rotation (rad), base frame, per unit (m or rad) of each error source "
          f"(|values| < {ROUNDING:g} shown as 0)")
    if args.q is None and not machine.loops:
        print(f"  configuration (rad, m): {' '.join(f'{name}={value:.6g}' for name, value in zip(machine.moving_joints, q[0]))}")
    print(eij_table(machine.parameters, eij, rows))
    return 0


def eij_table(parameters: list, eij: np.ndarray, rows: tuple[str, ...]) -> str:
    """The terminal table: index, name, unit, then one column per tool twist component; the name
    and unit columns as wide as their longest entry, so that every column stays in line."""
    name_width = max([len("error source"), *(len(p.name) for p in parameters)])
    unit_width = max([len("unit"), *(len(p.unit) for p in parameters)])
    lines = [f"  {'#':>3}  {'error source':<{name_width}} {'unit':<{unit_width}}" + "".join(f"{r:>11}" for r in rows)]
    for column, parameter in enumerate(parameters):
        values = "".join(f"{v if abs(v) >= ROUNDING else 0.0:>11.4g}" for v in eij[:, column])
        lines.append(f"  {parameter.index:>3}  {parameter.name:<{name_width}} {parameter.unit:<{unit_width}}" + values)
    return "\n".join(lines)
