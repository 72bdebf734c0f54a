"""``kincal plan EXPERIMENT.yaml``: before measuring, how precisely will these set-ups pin each error source?

Nothing is measured or simulated: the predicted sigma of every kept ES is the linearised
covariance at the nominal machine with each instrument's datasheet noise
(:mod:`kincal.planning.plan`). ``--out DIR`` writes ``results.json`` (``command: plan``)
and ``report.html``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from kincal.commands import JIT_HELP, registry_from
from kincal.errors import ConfigError
from kincal.files.output_files import Output, write_all
from kincal.identification.experiment import Experiment, load_experiment
from kincal.planning.plan import plan
from kincal.model.kinematics import Kinematics
from kincal.report.results import RESULTS_MARKER, results_text


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("plan", help="predict, before measuring, the sigma of every error source the set-ups identify",
        description="Before measuring: from the experiment's set-ups at the nominal machine and the instruments' datasheet noise (no readings), say which error sources they will identify, which stay unobservable or correlated, and each kept one's predicted sigma (docs/planning.md).")
    parser.add_argument("experiment", type=Path, help="the experiment YAML file (its set-ups; no readings needed)")
    add_planning_arguments(parser)
    parser.add_argument("--eij", choices=("exact", "grid"), help="override how the EIJ is obtained")
    parser.set_defaults(func=run)


def add_planning_arguments(parser: argparse.ArgumentParser) -> None:
    """``--out`` and ``--jit``, shared by ``plan`` and ``design``."""
    parser.add_argument("--out", type=Path, help="write results.json and report.html into this folder")
    parser.add_argument("--jit", action="store_true", default=None,
                        help=JIT_HELP)


def with_eij(experiment: Experiment, choice: str | None) -> Experiment:
    """The experiment with ``--eij`` applied.

    Raises:
        ConfigError: ``--eij grid`` on an experiment without ``eij.shape``.
    """
    if choice is None:
        return experiment
    if choice == "grid" and not experiment.grid_shape:
        raise ConfigError("--eij grid needs 'eij.shape' in the experiment file", str(experiment.path))
    return dataclasses.replace(experiment, eij_method=choice)


def run(args: argparse.Namespace) -> int:
    from kincal.report.plan_results import plan_document, plan_text

    experiment = with_eij(load_experiment(args.experiment, registry_from(args), readings_required=False), args.eij)
    result = plan(experiment, Kinematics(experiment.machine, jit=args.jit))
    print(plan_text(result))
    document = plan_document(result)
    print_warnings(document)
    if args.out is not None:
        write_report(args.out, document)
    return 0


def print_warnings(document: dict[str, Any]) -> None:
    """Each warning of a document as a ``kincal: warning:`` line on standard error."""
    import sys

    for warning in document["warnings"]:
        print(f"kincal: warning: {warning}", file=sys.stderr)


def write_report(folder: Path, document: dict[str, Any], extra: list[Output] | None = None) -> None:
    """``results.json`` and ``report.html`` of a document (and ``extra`` files) into ``folder``, all or nothing.

    Raises:
        ConfigError: ``folder`` is a file, or a target exists that kincal did not write.
    """
    from kincal.report.html import REPORT_MARKER, report_html

    if folder.exists() and not folder.is_dir():
        raise ConfigError("--out must be a folder; a file of that name exists", str(folder))
    outputs: list[Output] = [*(extra or []), (folder / "results.json", results_text(document), RESULTS_MARKER),
                             (folder / "report.html", report_html(document), REPORT_MARKER)]
    write_all(outputs, [folder], error=ConfigError)
    print(f"\nwrote {', '.join(str(path) for path, _, _ in outputs)}")
