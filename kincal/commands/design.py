"""``kincal design EXPERIMENT.yaml``: choose, within a budget, the set-ups that pin the error sources best.

The experiment's ``design`` block names the candidate set-ups, the budget and the criterion
(:mod:`kincal.planning.design_block`); the choice is greedy with exchange passes
(:mod:`kincal.planning.selection`). ``--out DIR`` writes the designed experiment
(``<name>_designed.yaml``, which ``kincal run`` accepts), ``results.json`` (``command: design``)
and ``report.html``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kincal.commands import registry_from
from kincal.commands.plan import add_planning_arguments, print_warnings, write_report
from kincal.planning.design import MARKER, design, designed_text, load_design
from kincal.model.kinematics import Kinematics


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("design", help="choose the candidate set-ups of the experiment's design block that pin the error sources best",
        description="Choose, within the design block's budget, the candidate set-ups that pin the error sources best (D, A or worst-case criterion), and write the designed experiment with its plan against yours (docs/planning.md).")
    parser.add_argument("experiment", type=Path, help="the experiment YAML file with a design block")
    add_planning_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from kincal.report.plan_results import design_document, design_text

    problem = load_design(args.experiment, registry_from(args))
    result = design(problem, Kinematics(problem.experiment.machine, jit=args.jit))
    print(design_text(result))
    name = f"{args.experiment.stem}_designed.yaml"
    document = design_document(result, name if args.out is not None else None)
    print_warnings(document)
    if args.out is not None:
        write_report(args.out, document, [(args.out / name, designed_text(result), MARKER)])
    return 0
