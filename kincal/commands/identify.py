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
from kincal.errors import ConfigError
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
    missing = [entry for entry, file in zip(experiment.setups, files) if file is None and entry.readings is None]
    if missing:
        names = ", ".join(measurement_file(Path(), entry).name for entry in experiment.setups if entry.readings is None)
        raise ConfigError(
            f"set-up '{missing[0].label}' has no measurement file: give --measurements DIR, a folder with one <instrument>_<setup>.csv "
            f"per set-up (here {names}), or simulate them with kincal run {args.experiment} (--out DIR writes DIR/measurements/ so)",
            str(args.experiment),
        )
    if args.measurements is not None:
        if not args.measurements.is_dir():
            raise ConfigError("--measurements takes a folder of <instrument>_<setup>.csv files, one per set-up", str(args.measurements))
        absent = [(entry, file) for entry, file in zip(experiment.setups, files) if file is not None and not file.is_file()]
        if absent:
            found = sorted(p.name for p in args.measurements.glob("*.csv"))
            raise ConfigError(
                f"no file {absent[0][1].name} for set-up '{absent[0][0].label}'; --measurements DIR holds one "
                f"<instrument>_<setup>.csv per set-up ({', '.join(f.name for f in files if f is not None)}); found: {', '.join(found) or 'no CSV file'}",
                str(args.measurements),
            )
    # the set-ups name the files read, so that the results' provenance hashes those
    experiment = dataclasses.replace(experiment, setups=[dataclasses.replace(e, measurements=f) for e, f in zip(experiment.setups, files)])
    note_large_work(experiment)
    loaded = time.perf_counter()
    result = identify(experiment, files, Kinematics(experiment.machine, jit=args.jit), held_out(experiment, args))
    return finish(result, args, "identify", loaded - started, started)
