"""``kincal predict EXPERIMENT.yaml POSES.csv [--out PREDICTED.csv]``: predicted positions with their standard deviation.

Identifies the experiment again (as ``kincal compensate`` does: ``OUT/experiment.yaml`` of
``kincal calibrate`` or ``kincal run`` reproduces its fit), then, at each row of the CSV (joint
values, or tool poses reached by the nominal inverse kinematics; the trajectory format of
``docs/compensation.md``), the position the instrument of a set-up given by postures would read
and its standard deviation from the identified parameters' covariance,
``σ_i = sqrt(diag(J_i C J_i^T))`` (:mod:`kincal.identification.prediction`, ``docs/fitting.md``).
Prints a table (mm, µm); ``--out`` writes a CSV (m), whole or not at all, never over a file
kincal did not write.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from kincal.commands import JIT_HELP, registry_from
from kincal.commands.fitting import add_fitting_arguments
from kincal.commands.run import add_simulation_arguments, apply_overrides
from kincal.compensation.trajectory_files import read_trajectory
from kincal.errors import ConfigError, PoseError
from kincal.files.output_files import check_writable, exact_number, write_output
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import check_strictly, identify
from kincal.identification.prediction import Prediction, predict
from kincal.model.kinematics import Kinematics

PREDICTION_MARKER = "# kincal predicted positions"
PREDICTION_COLUMNS = ("sample", "x", "y", "z", "sigma_x", "sigma_y", "sigma_z", "sigma", "sigma_um", "expected_error", "expected_error_um")
"""``x,y,z`` the predicted position in the instrument frame (m), ``sigma_*`` its standard deviation
per axis and ``sigma = sqrt(sigma_x² + sigma_y² + sigma_z²)`` (m), ``sigma_um`` the same in µm;
``expected_error`` the RMS distance expected between a new reading and the prediction (m: the
parameters' part and what the model does not explain), ``expected_error_um`` the same in µm."""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "predict", help="predicted positions at new joint values or tool poses, with their standard deviation",
        description="Identify the experiment (e.g. the experiment.yaml kincal calibrate wrote) and predict, at each row of the CSV, "
        "the position its instrument would read, with the standard deviation from the identified parameters' covariance.",
    )
    parser.add_argument("experiment", type=Path, help="the experiment file (YAML), e.g. OUT/experiment.yaml of kincal calibrate")
    parser.add_argument("poses", type=Path, metavar="POSES.csv",
                        help="one row per pose; columns: the actuated joints (URDF names; m, rad), "
                        "or the machine's task coordinates (x,y,z in m; rx,ry,rz in rad): reached by the nominal inverse kinematics")
    parser.add_argument("--out", type=Path, metavar="PREDICTED.csv", help="also write the predictions: " + ", ".join(PREDICTION_COLUMNS))
    parser.add_argument("--setup", metavar="INSTRUMENT/SETUP", help="the set-up whose instrument reads (default: the first given by postures)")
    parser.add_argument("--jit", action="store_true", default=None,
                        help=JIT_HELP)
    add_simulation_arguments(parser)
    add_fitting_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    experiment = apply_overrides(load_experiment(args.experiment, registry_from(args)), args)
    if args.cross_validate is None:  # predict shows no cross-validation (an experiment.yaml of kincal 0.1 may ask for it)
        experiment = dataclasses.replace(experiment, cross_validate=None)
    trajectory = read_trajectory(args.poses, experiment.machine)
    if args.out is not None:
        if args.out.resolve() == args.poses.resolve():
            raise ConfigError("--out is the poses file itself; write the predictions to another file", str(args.out))
        check_writable(args.out, PREDICTION_MARKER, error=ConfigError)
    for warning in trajectory.warnings:
        print(f"kincal: warning: {warning}", file=sys.stderr)
    result = identify(experiment, kinematics=Kinematics(experiment.machine, jit=args.jit))
    if args.strict:
        check_strictly(result)
    try:
        if trajectory.joints is not None:
            prediction = predict(result, joints=trajectory.joints, setup=args.setup)
        else:
            targets = trajectory.targets(result.kinematics)  # a serial arm's inverse kinematics starts at the file's joint columns, if any
            prediction = predict(result, poses=targets.poses, setup=args.setup, guess=targets.guess)
    except PoseError as error:
        raise type(error)(error.message, error.pose, error.sample, trajectory.where(error.sample)) from error
    print(table(prediction, trajectory.path.name))
    if args.out is not None:
        write_output(args.out, prediction_text(prediction, trajectory.path.name, str(args.experiment)), PREDICTION_MARKER, error=ConfigError)
        print(f"wrote {args.out}")
    return 0


def table(prediction: Prediction, source: str) -> str:
    """The terminal table: sample, predicted x, y, z (mm) and the standard deviations (µm)."""
    lines = [
        f"predicted positions in the frame of {prediction.setup} at the {len(prediction.positions)} poses of {source}",
        f"{'sample':>6} {'x mm':>12} {'y mm':>12} {'z mm':>12} {'σx µm':>9} {'σy µm':>9} {'σz µm':>9} {'σ µm':>9} {'error µm':>9}",
    ]
    rows = zip(prediction.positions, prediction.sigma, prediction.radius, prediction.error_radius)
    for i, (position, sigma, radius, error) in enumerate(rows):
        lines.append(f"{i:>6} " + " ".join(f"{v * 1e3:>12.4f}" for v in position) + " "
                     + " ".join(f"{v * 1e6:>9.2f}" for v in (*sigma, radius, error)))
    lines.append("σ: the parameters' uncertainty; error: the RMS distance expected between a new reading and the prediction "
                 "(σ and what the model does not explain)")
    return "\n".join(lines)


def prediction_text(prediction: Prediction, source: str, experiment: str) -> str:
    """The CSV of :data:`PREDICTION_COLUMNS` (m; ``sigma_um`` µm), with its marker and provenance comments."""
    lines = [
        PREDICTION_MARKER,
        f"# experiment: {experiment}; poses: {source}; frame: the instrument of {prediction.setup}",
        "# sigma: sqrt(diag(J C J^T)), C the identified parameters' covariance, J the reading's derivative (docs/fitting.md)",
        "# expected_error: sqrt(sigma^2 + what the model does not explain), the RMS distance of a new reading from x,y,z",
        "# units: x=m, y=m, z=m, sigma_x=m, sigma_y=m, sigma_z=m, sigma=m, sigma_um=um, expected_error=m, expected_error_um=um",
        ",".join(PREDICTION_COLUMNS),
    ]
    rows = zip(prediction.positions, prediction.sigma, prediction.radius, prediction.error_radius)
    for i, (position, sigma, radius, error) in enumerate(rows):
        values = [exact_number(float(v)) for v in (*position, *sigma, radius)]
        lines.append(",".join([str(i), *values, f"{radius * 1e6:.3f}", exact_number(float(error)), f"{error * 1e6:.3f}"]))
    return "\n".join(lines) + "\n"

