"""``kincal eij MACHINE --pose ...``: the extended inverse Jacobian at one tool pose."""

from __future__ import annotations

import argparse
import json

import numpy as np

from kincal.commands.show import open_machine
from kincal.errors import ConfigError
from kincal.model.kinematics import Kinematics
from kincal.model.task_poses import poses_from_task

ROUNDING = 1e-12


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eij", help="the 6 x n extended inverse Jacobian at one tool pose")
    parser.add_argument("machine", help="a bundled machine name, or a machine YAML / URDF file")
    parser.add_argument("--pose", nargs="+", type=float, required=True, metavar="V",
                        help="the tool pose in task coordinates (m; rotation-vector components in rad)")
    parser.add_argument("--tool", help="tool link, for a bare URDF")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--jit", action="store_true", default=None,
                        help="compile the kinematics to C with the system compiler (cached on disk); by default only batches of 2,000+ poses are")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    machine = open_machine(args)
    if len(args.pose) != len(machine.task):
        raise ConfigError(f"--pose needs {len(machine.task)} values ({' '.join(machine.task)}), got {len(args.pose)}")
    kinematics = Kinematics(machine, jit=args.jit)
    q = kinematics.solve_inverse(poses_from_task(machine.task, np.array([args.pose])))
    eij = kinematics.eij(q)[0]
    rows = ("dx", "dy", "dz", "drx", "dry", "drz")
    if args.json:
        print(json.dumps({
            "machine": machine.name, "pose": dict(zip(machine.task, args.pose)),
            "configuration": dict(zip(machine.moving_joints, q[0].tolist())),
            "rows": list(rows), "units": "tool translation (m) and rotation (rad) in the base frame per unit (m or rad) of each error source",
            "columns": list(machine.parameter_names), "eij": eij.tolist(),
        }, indent=1))
        return 0
    print(f"EIJ of {machine.name} at {' '.join(f'{c}={v:g}' for c, v in zip(machine.task, args.pose))}: "
          f"tool translation (m) and rotation (rad), base frame, per unit (m or rad) of each error source "
          f"(|values| < {ROUNDING:g} shown as 0)")
    print(f"  {'#':>3}  {'error source':<24} {'unit':<4}" + "".join(f"{r:>11}" for r in rows))
    for column, parameter in enumerate(machine.parameters):
        print(f"  {parameter.index:>3}  {parameter.name:<24} {parameter.unit:<4}" + "".join(f"{v if abs(v) >= ROUNDING else 0.0:>11.4g}" for v in eij[:, column]))
    return 0
