"""``kincal machines``: list the bundled machines (and those plugins provide)."""

from __future__ import annotations

import argparse

from kincal.commands import registry_from
from kincal.model.catalog import machine_files


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("machines", help="list the bundled machines",
        description="List the bundled machines and the machine folders plugins provide, each with its file: the names show, eij, tolerance and an experiment's machine: key accept.")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    for name, path in machine_files(registry_from(args).machine_dirs).items():
        print(f"{name:<20} {path}")
    return 0
