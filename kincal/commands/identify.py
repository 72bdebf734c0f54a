"""``kincal identify EXPERIMENT.yaml --measurements DIR``: the pipeline on measured files.

The same fit, flags and outputs as ``kincal run`` (:mod:`kincal.commands.run`); the experiment's
``simulation`` block is ignored.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from kincal.commands import registry_from
from kincal.commands.run import add_common_arguments, apply_overrides, check_output_folder, finish, held_out, measurement_file, note_large_work
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import identify
from kincal.model.kinematics import Kinematics


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("identify", help="identify from measured files (the experiment's simulation block is ignored)",
        description="Identify the error sources from measured files: --measurements DIR with one <instrument>_<setup>.csv per set-up (e.g. bb_A.csv), or the files the experiment names; the simulation block is ignored. The same fit, flags and outputs as kincal run.")
    add_common_arguments(parser, simulates=False)
    parser.add_argument("--measurements", type=Path, metavar="DIR",
                        help="folder with one <instrument>_<setup>.csv per set-up (default: the files the experiment names)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    check_output_folder(args.out)
    experiment = apply_overrides(load_experiment(args.experiment, registry_from(args)), args)
    experiment = dataclasses.replace(experiment, simulated=False, true_errors={})
    files = [measurement_file(args.measurements, entry) if args.measurements else entry.measurements for entry in experiment.setups]
    # the set-ups name the files read, so that the results' provenance hashes those
    experiment = dataclasses.replace(experiment, setups=[dataclasses.replace(e, measurements=f) for e, f in zip(experiment.setups, files)])
    note_large_work(experiment)
    loaded = time.perf_counter()
    result = identify(experiment, files, Kinematics(experiment.machine, jit=args.jit), held_out(experiment, args.validate))
    return finish(result, args, "identify", loaded - started, started)
