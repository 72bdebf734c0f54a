"""``kincal compensate EXPERIMENT.yaml --trajectory POSES.csv --out commands.csv``: corrected actuator commands.

Identifies the experiment's machine, builds the NC of the chosen strategy (``docs/compensation.md``)
and turns each target of the trajectory (a tool pose, or joint values whose nominal tool pose is
the target) into the actuator commands that NC sends. Optionally
writes the NC parameter file, strategy C's correction table, the calibrated machine, and, for a
simulated experiment, prints every strategy's residual error and plots the radial error on a circle.
The NC is given the posterior mean of the identification (``kincal.compensation.shrinkage``), and
a strategy predicted to leave more than no compensation on the validation poses is refused
unless ``--force`` (``kincal.compensation.expected_residual``).
Every output is computed first and written atomically; on an error nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from kincal.commands import JIT_HELP, registry_from
from kincal.commands.fitting import add_fitting_arguments
from kincal.commands.run import add_simulation_arguments, apply_overrides, measurement_file
from kincal.compensation.calibrated_machine import calibrated_machine_outputs
from kincal.compensation.expected_residual import ExpectedResidual, predict, refuse_worse_than_none, validation_eij
from kincal.compensation.nc_parameters import NC_MARKER, TABLE_MARKER, correction_table_text, nc_parameters_text
from kincal.compensation.residual_error import compare_strategies, validation_targets
from kincal.compensation.shrinkage import shrink
from kincal.compensation.strategies import STRATEGIES, Compensation, NcModel, compensate, correction_table, uncompensated
from kincal.compensation.trajectory_files import COMMANDS_MARKER, commands_text, read_trajectory
from kincal.errors import CompensationError, ConfigError, PoseError
from kincal.files.output_files import check_writable, write_all
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import Identification, check_strictly, identify
from kincal.model.kinematics import Kinematics
from kincal.report.results import RESULTS_MARKER, finite, results_document, results_text
from kincal.report.units import parameter_display


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compensate", help="turn a trajectory of tool poses into compensated actuator commands",
        description="Identify the experiment, build the compensated NC (strategy A, B or C of docs/compensation.md) and "
        "write the actuator commands for each tool pose of the trajectory.",
    )
    parser.add_argument("experiment", type=Path, help="the experiment file (YAML)")
    parser.add_argument("--measurements", type=Path, metavar="DIR",
                        help="identify from measured files, one <instrument>_<setup>.csv per set-up (the simulation block is ignored)")
    parser.add_argument("--trajectory", type=Path, required=True, metavar="POSES.csv",
                        help="targets, one per row; columns: the machine's task coordinates (x,y,z in m; rx,ry,rz in rad), "
                        "or its actuated joints (URDF names; m, rad): the nominal tool pose at those joint values")
    parser.add_argument("--out", type=Path, required=True, metavar="COMMANDS.csv",
                        help="the commands: sample, the target, one column per actuated joint (m or rad), the correction d_*")
    parser.add_argument("--strategy", choices=STRATEGIES, default="C",
                        help="none: nominal NC; A: full identification, nc subset; B: identification of the nc subset; "
                        "C: A plus the extended inverse kinematics (default)")
    parser.add_argument("--extra", nargs="+", metavar="ES",
                        help="strategy C: the error sources the extended inverse kinematics compensates "
                        "(default: the machine's nc_model.extended, else every identified error source outside the NC model)")
    parser.add_argument("--nc-parameters", type=Path, metavar="NC.yaml", help="also write the NC parameter file")
    parser.add_argument("--table", type=Path, metavar="TABLE.csv", help="strategy C: also write the correction over a grid of the workspace")
    parser.add_argument("--table-shape", type=int, nargs="+", metavar="N",
                        help="nodes per task coordinate of the table (default: the experiment's EIJ grid, else 5 each)")
    parser.add_argument("--calibrated-machine", type=Path, metavar="DIR",
                        help="also write the calibrated machine (URDF + YAML, errors of the full identification) into DIR")
    parser.add_argument("--residuals", action="store_true",
                        help="simulated experiments: print the residual error of every strategy (circles, validation poses, the trajectory)")
    parser.add_argument("--plot", type=Path, metavar="PLOT.png",
                        help="simulated experiments: plot the radial error of every strategy on a circle (see --circle)")
    parser.add_argument("--circle", metavar="INSTRUMENT/SETUP", help="the circle of --plot (default: the first ball-bar set-up)")
    parser.add_argument("--report", type=Path, metavar="DIR",
                        help="also write results.json and report.html of the identification and the compensation into DIR "
                        "(simulated experiments: every strategy's residual on the true machine, with a radial-error plot per circle)")
    parser.add_argument("--no-shrink", dest="shrink", action="store_false",
                        help="give the NC the raw least-squares values instead of their posterior mean (docs/compensation.md)")
    parser.add_argument("--force", action="store_true",
                        help="write the outputs even when the strategy is predicted to leave more than no compensation on the validation poses")
    parser.add_argument("--jit", action="store_true", default=None,
                        help=JIT_HELP)
    parser.add_argument("--timings", action="store_true",
                        help="print the seconds of every phase: identification, compensation, residual error, outputs, report and write; total")
    add_simulation_arguments(parser)
    add_fitting_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    experiment = apply_overrides(load_experiment(args.experiment, registry_from(args)), args)
    if args.cross_validate is None and not args.report:  # a report nothing here shows (an experiment.yaml of kincal 0.1 may ask for it)
        experiment = dataclasses.replace(experiment, cross_validate=None)
    files = None
    if args.measurements is not None:
        experiment = dataclasses.replace(experiment, simulated=False, true_errors={})
        files = [measurement_file(args.measurements, entry) for entry in experiment.setups]
        # the set-ups name the files read, so that the report's provenance hashes those
        experiment = dataclasses.replace(experiment, setups=[dataclasses.replace(e, measurements=f) for e, f in zip(experiment.setups, files)])
    machine = experiment.machine
    if args.extra and args.strategy != "C":
        raise CompensationError(f"--extra is for strategy C, not {args.strategy}")
    if args.table and args.strategy != "C":
        raise CompensationError(f"--table is strategy C's correction; strategy {args.strategy} has none")
    if args.plot and args.plot.suffix.lower() != ".png":
        raise CompensationError("the plot is a PNG: give a file name ending in .png", str(args.plot))
    if args.out.resolve() == args.trajectory.resolve():
        raise CompensationError("--out is the trajectory itself; write the commands to another file", str(args.out))
    trajectory = read_trajectory(args.trajectory, machine)
    for warning in trajectory.warnings:
        print(f"kincal: warning: {warning}", file=sys.stderr)
    for path, marker in ((args.out, COMMANDS_MARKER), (args.nc_parameters, NC_MARKER), (args.table, TABLE_MARKER)):
        if path is not None:
            check_writable(path, marker, error=CompensationError)

    loaded = time.perf_counter()
    identification = identify(experiment, files, Kinematics(machine, jit=args.jit))
    if args.strict:
        check_strictly(identification)
    lap = time.perf_counter()
    compensation = compensate(identification, args.strategy, args.extra, args.shrink)
    predicted, predicted_none = _predictions(identification, compensation)
    if predicted is not None and not args.force:
        refuse_worse_than_none(compensation, predicted, predicted_none, "nothing written; --force writes it anyway")
    nc = NcModel(identification.kinematics, compensation)
    try:
        targets = trajectory.targets(identification.kinematics)
        configurations, corrections = nc.plan(targets.poses, targets.guess)
    except PoseError as error:
        raise type(error)(error.message, error.pose, error.sample, trajectory.where(error.sample)) from error
    commands = configurations[:, identification.kinematics.actuated_index]
    # every phase of the command in the report's timings, not only the identification's
    timings = {"load": loaded - started, **identification.timings}
    timings["compensation"], lap = time.perf_counter() - lap, time.perf_counter()

    outputs = []
    nc_name = args.nc_parameters.name if args.nc_parameters else ""
    outputs.append((args.out, commands_text(trajectory, compensation, commands, corrections, nc_name, targets), COMMANDS_MARKER))
    if args.table:
        shape = args.table_shape or (list(experiment.grid_shape) if experiment.grid_shape else [5] * len(machine.task))
        if len(shape) != len(machine.task):
            raise ConfigError(f"--table-shape needs {len(machine.task)} numbers ({' '.join(machine.task)}), got {len(shape)}")
        outputs.append((args.table, correction_table_text(correction_table(nc, shape), compensation), TABLE_MARKER))
    if args.nc_parameters:
        text = nc_parameters_text(compensation, str(args.experiment), args.table.name if args.table else None)
        outputs.append((args.nc_parameters, text, NC_MARKER))
    results = None
    if args.residuals or args.plot or (args.report and experiment.simulated):
        try:
            results = compare_strategies(identification, extra=args.extra, targets=targets, shrink=args.shrink)
        except PoseError as error:  # on the trajectory: its file and line
            raise type(error)(error.message, error.pose, error.sample, trajectory.where(error.sample) if ": trajectory: " in error.message
                              else error.where) from error
        timings["residual_error"], lap = time.perf_counter() - lap, time.perf_counter()
    if args.plot:
        from kincal.report.plots import curves_for, radial_error_figure

        circles = list(results[0].circles)
        if not circles:
            raise CompensationError("--plot needs a circle set-up (a ball bar) in the experiment")
        circle = args.circle or circles[0]
        title = f"{machine.name}: radial error of the tool point on circle {circle}{_circle_text(experiment, circle)}"
        plane = next(((e.setup.u, e.setup.v) for e in experiment.setups if e.label == circle and hasattr(e.setup, "u")), None)
        outputs.append((args.plot, radial_error_figure(curves_for(results, circle), title, plane), None))
    folders: tuple[Path, ...] = ()
    if args.calibrated_machine:
        outputs += calibrated_machine_outputs(args.calibrated_machine, machine, identification.values(), note=f"identified from {args.experiment}")
        folders = (args.calibrated_machine,)
    timings["outputs"], lap = time.perf_counter() - lap, time.perf_counter()  # the commands, table, plot and machine files computed
    if args.report:
        identification.timings = timings
        outputs += report_outputs(args.report, identification, compensation, results, predicted)
        folders += (args.report,)
        timings = {**timings, "report": time.perf_counter() - lap}
        lap = time.perf_counter()
    write_all(outputs, folders, error=CompensationError)
    timings["write"] = time.perf_counter() - lap

    print(f"strategy  {compensation.label}: {len(commands)} poses -> {args.out}")
    print_parameters(compensation)
    if predicted is not None:
        print(f"predicted validation rms {predicted.rms * 1e6:.3g} ± {predicted.sigma * 1e6:.2g} µm (none: {predicted_none.rms * 1e6:.3g} µm)"
              f"{'  WORSE than none, written with --force' if compensation.strategy != 'none' and predicted.rms > predicted_none.rms else ''}")
    for path, _, _ in outputs[1:]:
        print(f"wrote     {path}")
    if results is not None and args.residuals:
        print_residuals(results)
    if args.timings:
        print("timings (s): " + ", ".join(f"{phase} {seconds:.3f}" for phase, seconds in timings.items())
              + f"; total {time.perf_counter() - started:.3f}")
    return 0


def _predictions(identification: Identification, compensation: Compensation) -> tuple[ExpectedResidual | None, ExpectedResidual | None]:
    """The predicted validation RMS of the compensation and of none; (None, None) with a warning when the machine has no validation poses."""
    try:
        checks = validation_targets(identification.kinematics)
        eij = validation_eij(identification.kinematics, checks)
    except (ConfigError, PoseError) as error:
        print(f"kincal: warning: no predicted residual: {error}", file=sys.stderr)
        return None, None
    posterior = shrink(identification)
    return (predict(identification, compensation, checks, posterior, eij),
            predict(identification, uncompensated(identification.experiment.machine), checks, posterior, eij))


def print_parameters(compensation: Compensation) -> None:
    """What the NC is given, per parameter the strategy writes: the raw value ± sigma, the value written and why."""
    machine = compensation.machine
    shrinkage = compensation.shrinkage
    written = set(np.flatnonzero(compensation.nc_values)) | set(compensation.extra)
    if shrinkage is not None:
        written |= {e.column for e in shrinkage.entries if e.column < len(machine.parameters) and (machine.parameters[e.column].nc or e.column in compensation.extra)}
    if not written:
        return
    print(f"  {'ES':>3}  {'name':<24} {'raw':>11} {'± sigma':>10} {'written':>11} {'unit':<6} role      why")
    for i in sorted(written):
        p = machine.parameters[i]
        scale, unit = parameter_display(p)
        role = "extended" if i in compensation.extra else "nc"
        entry = shrinkage.entry(i) if shrinkage is not None else None
        raw = f"{entry.raw * scale:>11.4g} {entry.sigma * scale:>10.3g}" if entry else f"{'':>11} {'':>10}"
        why = entry.reason if entry else ("not identified" if shrinkage is not None else "")
        print(f"  {p.index:>3}  {p.name:<24} {raw} {(compensation.nc_values[i] + compensation.extra_values[i]) * scale:>11.4g} {unit:<6} {role:<9} {why}")


def report_outputs(folder: Path, identification: Identification, compensation: Compensation, results: list | None,
                   predicted: ExpectedResidual | None = None) -> list:
    """``results.json`` (command ``compensate``, with its ``compensation`` section) and ``report.html`` in ``folder``."""
    from kincal.report.compensation_results import compensation_section
    from kincal.report.html import REPORT_MARKER, report_html

    document = results_document(identification, "compensate")
    document["compensation"] = finite(compensation_section(compensation, identification.experiment.machine.parameters, results, predicted))
    return [(folder / "results.json", results_text(document), RESULTS_MARKER), (folder / "report.html", report_html(document), REPORT_MARKER)]


def print_residuals(results: list) -> None:
    """The residual table, µm: radial error on each circle (p-v / rms), validation position error (rms / max),
    the validation rms predicted from the identification (± its sigma),
    and on the trajectory the position error (rms / max) and the largest rotation error (µrad; a tool-axis task: of the tool axis)."""
    circles = list(results[0].circles)
    header = "".join(f"{c + ' p-v/rms':>22}" for c in circles)
    angle = "axis max µrad" if any(c in ("i", "j", "k") for c in results[0].compensation.machine.task) else "rot max µrad"  # the tool axis's error
    header += f"{'validation rms/max':>22}{'predicted rms':>20}" + (f"{'trajectory rms/max':>22}{angle:>14}" if results[0].targets is not None else "")
    print(f"\nresidual error (µm), tool point, true machine\n  {'strategy':<28}{header}")
    for result in results:
        cells = "".join(f"{r.peak_to_valley * 1e6:>13.3f} /{r.rms * 1e6:>7.3f}" for r in result.circles.values())
        cells += f"{result.validation_rms * 1e6:>13.3f} /{result.validation_max * 1e6:>7.3f}"
        cells += f"{result.predicted.rms * 1e6:>12.3f} ±{result.predicted.sigma * 1e6:>6.3f}" if result.predicted is not None else f"{'':>20}"
        if result.targets is not None:
            t = result.targets
            cells += f"{t.position_rms * 1e6:>13.3f} /{t.position_max * 1e6:>7.3f}{t.rotation_max * 1e6:>14.3f}"
        print(f"  {result.compensation.label[:28]:<28}{cells}")


def _circle_text(experiment, label: str) -> str:
    """`` (150 mm, YZ plane)`` for a circle set-up ``instrument/setup``, or empty."""
    import numpy as np

    for entry in experiment.setups:
        if f"{entry.instrument_label}/{entry.setup.label}" == label and hasattr(entry.setup, "radius"):
            normal = np.cross(entry.setup.u, entry.setup.v)
            planes = {2: "XY", 0: "YZ", 1: "ZX"}
            axis = int(np.argmax(np.abs(normal)))
            plane = f"{planes[axis]} plane" if abs(abs(normal[axis]) - 1.0) < 1e-9 else f"normal {np.round(normal, 3).tolist()}"
            return f" ({entry.setup.radius * 1e3:g} mm, {plane})"
    return ""
