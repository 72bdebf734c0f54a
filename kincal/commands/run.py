"""``kincal run EXPERIMENT.yaml``: the whole identification pipeline, printed as the paper's Table 3."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

from kincal.commands import JIT_HELP, registry_from
from kincal.commands.fitting import add_fitting_arguments, with_fitting
from kincal.errors import ConfigError
from kincal.files.measurement_csv import MARKER as MEASUREMENT_MARKER
from kincal.files.output_files import Output, check_replaceable_folder, write_all, written_by_kincal
from kincal.files.paths import is_file
from kincal.identification.experiment import Experiment, SetupEntry, load_experiment
from kincal.identification.limits import MAX_GRID_NODES, MAX_READINGS, check_limits
from kincal.identification.pipeline import HeldOut, Identification, check_strictly, identify
from kincal.model.kinematics import Kinematics
from kincal.report.headline import headline_lines
from kincal.report.results import RESULTS_MARKER, format_table, results_document, results_text


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="run an experiment: simulate or read measurements, identify, report",
        description="Run an experiment: simulate its readings (simulation block) or read its measurement files, identify the error sources, print the identified values as the paper's Table 3 and, with --out, write results.json and report.html (docs/experiment-format.md).")
    add_common_arguments(parser)
    add_simulation_arguments(parser)
    parser.set_defaults(func=run)


def add_simulation_arguments(parser: argparse.ArgumentParser) -> None:
    """``--noise`` and ``--seed``: overrides of a simulated experiment's noise (``run``, ``compensate``, ``predict``)."""
    parser.add_argument("--noise", help="simulated experiments: override the simulation noise: none, datasheet, or a factor of the datasheet noise")
    parser.add_argument("--seed", type=int, help="simulated experiments: override the seed of the simulated noise (simulation.seed)")


def add_common_arguments(parser: argparse.ArgumentParser, simulates: bool = True) -> None:
    """Arguments shared by ``run`` and ``identify`` (``simulates``: whether the command may simulate readings, as ``run`` does)."""
    parser.add_argument("experiment", type=Path, help="the experiment YAML file")
    parser.add_argument("--out", type=Path, help="write results.json and report.html into this folder (an empty one, or kincal's)"
                        + (", and for a simulated experiment its readings as measurements/<instrument>_<setup>.csv" if simulates else ""))
    parser.add_argument("--validate", type=Path, action="append", metavar="HELD_OUT_DIR",
                        help="held-out readings of the same set-ups in the same session, one <instrument>_<setup>.csv each: residual "
                             "before and after calibration; repeatable")
    parser.add_argument("--validate-new-session", type=Path, action="append", metavar="OTHER_DAY_DIR",
                        help="held-out readings of another session (instrument moved), one <instrument>_<setup>.csv each: scored with "
                             "each instrument registered again on them alone, the calibrated machine held fixed; repeatable")
    parser.add_argument("--eij", choices=("exact", "grid"), help="override how the EIJ is obtained")
    parser.add_argument("--timings", action="store_true", help="print how the wall time splits")
    parser.add_argument("--jit", action="store_true", default=None,
                        help=JIT_HELP)
    parser.add_argument("--max-readings", type=int, metavar="N", help=f"allow up to N readings (default {MAX_READINGS:,}; docs/limits.md)")
    parser.add_argument("--max-grid-nodes", type=int, metavar="N", help=f"allow an EIJ grid of up to N nodes (default {MAX_GRID_NODES:,})")
    add_fitting_arguments(parser)


def apply_overrides(experiment: Experiment, args: argparse.Namespace) -> Experiment:
    """The experiment with the command line's overrides."""
    changes: dict[str, object] = {}
    eij = getattr(args, "eij", None)  # compensate and predict take the fitting and simulation overrides only
    if eij == "exact":
        changes["eij_method"] = "exact"
    elif eij == "grid":
        if not experiment.grid_shape:
            raise ConfigError("--eij grid needs 'eij.shape' in the experiment file", str(experiment.path))
        changes["eij_method"] = "grid"
    if getattr(args, "noise", None) is not None:
        noise: str | float = args.noise
        if noise not in ("none", "datasheet"):
            try:
                noise = float(noise)
            except ValueError:
                noise = -1.0
            if not (noise >= 0.0 and math.isfinite(noise)):
                raise ConfigError(f"--noise takes none, datasheet or a factor >= 0 of the datasheet noise, got {args.noise!r}")
        changes["noise"] = noise
    if getattr(args, "seed", None) is not None:
        changes["seed"] = args.seed
    limits = {name: getattr(args, f"max_{name}") for name in ("readings", "grid_nodes") if getattr(args, f"max_{name}", None) is not None}
    for name, value in limits.items():
        if value < 1:
            raise ConfigError(f"--max-{name.replace('_', '-')} takes a whole number >= 1, got {value}")
    if limits:
        changes["limits"] = dataclasses.replace(experiment.limits, **limits)
    return with_fitting(dataclasses.replace(experiment, **changes) if changes else experiment, args)


def note_large_work(experiment: Experiment) -> None:
    """Refuse an experiment past its ceilings; print its work estimate first when it is large (:mod:`kincal.identification.limits`)."""
    estimate = check_limits(experiment)
    if estimate.large:
        print(f"kincal: note: {estimate.describe()} (an estimate; docs/limits.md)", file=sys.stderr)


def held_out(experiment: Experiment, args: argparse.Namespace) -> list[HeldOut]:
    """The experiment's set-ups re-measured in the folders of ``--validate`` (same session) and ``--validate-new-session``."""
    sets = []
    for flag, session in (("validate", "same"), ("validate_new_session", "new")):
        for folder in getattr(args, flag, None) or []:
            if not folder.is_dir():
                raise ConfigError(f"--{flag.replace('_', '-')} takes a folder of <instrument>_<setup>.csv files (the set-ups measured again)", str(folder))
            sets.append(HeldOut(str(folder), list(experiment.setups), [measurement_file(folder, entry) for entry in experiment.setups], session))
    return sets


def measurement_file(folder: Path, entry: SetupEntry) -> Path:
    """Where a set-up's readings live in a measurement folder: ``<instrument>_<setup>.csv``."""
    return folder / f"{entry.instrument_label}_{entry.setup.label}.csv"


def check_output_folder(folder: Path | None) -> None:
    """Refuse an ``--out`` that exists and is neither empty nor kincal's output, before any work (as ``calibrate`` does).

    Raises:
        ConfigError: a file of that name exists, or a folder kincal did not write.
    """
    if folder is not None:
        check_replaceable_folder(folder, is_results_folder, error=ConfigError, option="--out", writer="kincal")


def is_results_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a kincal output: a ``results.json`` or a ``report.html`` kincal wrote (its marker line)."""
    from kincal.report.html import REPORT_MARKER

    return any(is_file(folder / name) and written_by_kincal(folder / name, marker)
               for name, marker in (("results.json", RESULTS_MARKER), ("report.html", REPORT_MARKER)))


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    check_output_folder(args.out)
    experiment = apply_overrides(load_experiment(args.experiment, registry_from(args)), args)
    note_large_work(experiment)
    loaded = time.perf_counter()
    result = identify(experiment, kinematics=Kinematics(experiment.machine, jit=args.jit), held_out=held_out(experiment, args))
    return finish(result, args, "run", loaded - started, started)


def finish(result: Identification, args: argparse.Namespace, command: str, load: float, started: float) -> int:
    """Print the headline, the table and the warnings, write ``--out``, print ``--timings``: the end of ``run`` and ``identify``.

    Raises:
        DataCheckError: with ``--strict``, the data checks failed (nothing is written).
    """
    if args.strict:
        check_strictly(result)
    document = results_document(result, command)
    if lines := headline_lines(document):
        print("\n".join(lines) + "\n")
    print(format_table(result))
    print_warnings(result)
    if args.out is not None:
        write_outputs(args.out, result, command, document)
    if args.timings:
        report_timings(result.timings, load, time.perf_counter() - started)
    return 0


def print_warnings(result: Identification) -> None:
    """Each warning as a ``kincal: warning:`` line on standard error."""
    for warning in result.warnings:
        print(f"kincal: warning: {warning}", file=sys.stderr)


def write_outputs(folder: Path, result: Identification, command: str, document: dict | None = None) -> None:
    """``results.json`` and ``report.html``, and for a simulation the measurement files it simulated, as one set.

    ``document`` is the identification's results document when it was already made (else it is made here).

    Every target is checked first (a file kincal did not write is never replaced, a symbolic
    link inside ``folder`` is not followed); then all are written together
    (:func:`kincal.files.output_files.write_all`): an error or Ctrl-C leaves the folder as it was.
    """
    from kincal.report.html import REPORT_MARKER, report_html

    before = time.perf_counter()
    if folder.exists() and not folder.is_dir():
        raise ConfigError("--out must be a folder; a file of that name exists", str(folder))
    if document is None:
        document = results_document(result, command)
    outputs: list[Output] = []
    folders = [folder]
    if result.experiment.simulated:
        outputs += simulated_measurements(folder / "measurements", result)
        folders.append(folder / "measurements")
    outputs += [(folder / "results.json", results_text(document), RESULTS_MARKER), (folder / "report.html", report_html(document), REPORT_MARKER)]
    write_all(outputs, folders, error=ConfigError, root=folder)
    result.timings["write"] = time.perf_counter() - before
    print(f"\nwrote {folder / 'results.json'}, {folder / 'report.html'}")


def simulated_measurements(folder: Path, result: Identification) -> list[Output]:
    """The simulated readings of every set-up as measurement files of ``folder``, each as its instrument writes it."""
    outputs: list[Output] = []
    start = 0
    with tempfile.TemporaryDirectory() as scratch:
        for setup_model, entry in zip(result.model.setups, result.experiment.setups):
            block = result.observed[start : start + setup_model.size].reshape(setup_model.setup.samples, -1)
            written = measurement_file(Path(scratch), entry)
            entry.instrument.write(written, entry.setup, block)
            outputs.append((measurement_file(folder, entry), written.read_bytes(), MEASUREMENT_MARKER))
            start += setup_model.size
    return outputs


def report_timings(timings: dict[str, float], load: float, total: float) -> None:
    """One line: seconds per phase (load = reading the files, graph, measurements, eij, solve, write)."""
    parts = {"load": load, **timings}
    print("timings (s): " + ", ".join(f"{k} {v:.3f}" for k, v in parts.items()) + f"; total {total:.3f}")
