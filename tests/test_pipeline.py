"""One identification pipeline for every machine: robust losses, held-out files, cross-validation, one report.

A PKM user with measured ball-bar files gets what a serial-robot user gets: ``kincal identify
--loss huber --validate DIR --out OUT`` rejects an outlier, judges the calibration on a second
measurement of the same circles, and writes ``results.json`` (schema 2) and ``report.html``.
The simulated "real machine" is the full nonlinear model with the paper's errors; the readings
carry the ball bar's datasheet noise (0.5 µm).
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import MACHINES

import kincal.commands.cli as cli
from kincal.errors import ConfigError
from kincal.identification.experiment import load_experiment
from kincal.identification.options import FitOptions
from kincal.identification.pipeline import identify

PAPER = MACHINES / "tsai_pkm" / "paper_experiment.yaml"
NOISE = 0.5e-6  # the ball bar's datasheet sigma (m)
OUTLIER = 40e-6  # one reading knocked by 40 µm (80 sigma): a bump of the bar, a bad reading


def kincal(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def corrupt(path, row: int, shift: float) -> None:
    """Add ``shift`` to the reading of data row ``row`` of a measurement CSV (comments kept)."""
    lines = path.read_text().splitlines()
    data = [i for i, line in enumerate(lines) if line and not line.startswith("#")][1:]  # after the header
    fields = next(csv.reader([lines[data[row]]]))
    fields[-1] = repr(float(fields[-1]) + shift)
    lines[data[row]] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """Two noisy measurements of the paper's three circles (training and held-out), one training reading an outlier."""
    folder = tmp_path_factory.mktemp("ballbar")
    for name, seed in (("train", 1), ("held_out", 2)):
        assert cli.main(["run", str(PAPER), "--noise", "datasheet", "--seed", str(seed), "--out", str(folder / name)]) == 0
    corrupt(folder / "train" / "measurements" / "bb_B.csv", 20, OUTLIER)
    return folder


def test_identify_measured_ballbar_files_with_huber_validation_and_report(measured, tmp_path, capsys):
    out = tmp_path / "out"
    status, stdout, _ = kincal(
        capsys, "identify", PAPER, "--measurements", measured / "train" / "measurements", "--loss", "huber",
        "--validate", measured / "held_out" / "measurements", "--out", out,
    )
    assert status == 0
    document = json.loads((out / "results.json").read_text())
    assert document["schema_version"] == 3 and document["command"] == "identify" and not document["simulated"]
    assert document["fit"]["loss"] == "huber" and document["fit"]["robust_scale"] == pytest.approx(1.0, rel=0.3)
    rejected = [(s["setup"], s["sample"]) for s in document["samples"] if s["rejected"]]
    assert ("bb/B", 20) in rejected and len(rejected) <= 3  # the outlier, and at most a couple of 3-sigma tails
    validation, = document["residuals"]["validation"]  # one held-out folder: one entry, of the same session
    assert validation["source"] == str(measured / "held_out" / "measurements") and validation["session"] == "same"
    inputs = {item["role"]: item["path"] for item in document["provenance"]["inputs"]}
    for label in "ABC":  # each held-out file named, as each training one
        assert Path(inputs[f"held-out bb/{label}"]).name == Path(inputs[f"measurements bb/{label}"]).name == f"bb_{label}.csv"
        assert Path(inputs[f"held-out bb/{label}"]).parent == measured / "held_out" / "measurements"
    # the held-out circles are predicted to their noise (the calibrated model is right) and far better than before
    assert validation["after"]["rms"] < 1.5 * NOISE < 0.1 * validation["before"]["rms"]
    by_name = {e["name"]: e for e in document["error_sources"]}
    assert by_name["back_torsion"]["identified"] == pytest.approx(np.radians(0.05), abs=5 * by_name["back_torsion"]["sigma"])
    report = (out / "report.html").read_text()
    assert "written by kincal" in report.splitlines()[1] and "Cross-validation" not in report
    assert "held-out" in report.lower() and "data:image/png;base64," in report


def test_huber_keeps_the_estimate_an_outlier_spoils_for_least_squares(measured):
    experiment = dataclasses.replace(load_experiment(PAPER), simulated=False, true_errors={}, eij_method="exact")
    files = [measured / "train" / "measurements" / f"bb_{label}.csv" for label in "ABC"]
    plain = identify(experiment, files)
    robust = identify(dataclasses.replace(experiment, fit=dataclasses.replace(experiment.fit, loss="huber")), files, plain.kinematics)
    assert plain.inliers.all() and not robust.inliers[51 + 20]
    truth = np.radians(0.05)
    torsion = [p.name for p in experiment.parameters].index("back_torsion")
    assert abs(robust.values()[torsion] - truth) < abs(plain.values()[torsion] - truth)
    assert robust.final.residual_rms < 0.2 * plain.final.residual_rms  # the outlier dominated the least-squares residual


def test_cross_validation_of_a_pkm_says_which_parameter_set_predicts(measured, capsys, tmp_path):
    status, stdout, err = kincal(
        capsys, "identify", PAPER, "--measurements", measured / "held_out" / "measurements", "--cross-validate", "5", "--out", tmp_path,
    )
    assert status == 0
    cv = json.loads((tmp_path / "results.json").read_text())["residuals"]["cross_validation"]
    assert cv["folds"] == 5 and set(cv["results"]) == {"none", "offsets", "full", "prior"}
    # the PKM's errors are not joint offsets alone: only the full geometry predicts held-out readings to the noise
    assert cv["results"]["full"]["rms"] < 2 * NOISE < cv["results"]["offsets"]["rms"] <= cv["results"]["none"]["rms"]
    assert "Cross-validation" in (tmp_path / "report.html").read_text()


def test_bad_fitting_flags_are_named(capsys):
    for argv, message in (
        (["--outlier-k", "0"], "--outlier-k takes a positive number of sigma"),
        (["--cross-validate", "1"], "--cross-validate takes K >= 2"),
        (["--correlation-tolerance", "2"], r"--correlation-tolerance takes a number in \(0, 1\)"),
    ):
        status, _, err = kincal(capsys, "run", PAPER, *argv)
        assert status == 2 and err.startswith("kincal: error:") and __import__("re").search(message, err), err
    with pytest.raises(ConfigError, match="unknown loss 'l2'; accepted: linear, huber, soft_l1, cauchy"):
        FitOptions(loss="l2")


def test_validate_needs_a_folder(capsys, tmp_path):
    status, _, err = kincal(capsys, "run", PAPER, "--validate", tmp_path / "missing")
    assert status == 2 and "--validate takes a folder" in err


# ----------------------------------------------------------------------------- a serial robot, calibrated then compensated

ARM = MACHINES / "arm6r" / "arm6r.urdf"
FAR_INSTRUMENT = np.array([[0.0, -1.0, 0.0, 2.5], [1.0, 0.0, 0.0, -1.0], [0.0, 0.0, 1.0, 0.4], [0.0, 0.0, 0.0, 1.0]])
TARGET = np.array([0.02, -0.03, 0.12, 1.0])  # a reflector 13 cm off the flange


def test_calibrate_then_compensate_a_serial_robot_on_joint_targets(arm6r, tmp_path, capsys):
    """``kincal calibrate`` writes an experiment that ``kincal compensate`` takes: joint targets reach the nominal poses on the true arm."""
    from kincal.compensation.residual_error import machine_motion
    from kincal.compensation.residual_error import validation_configurations

    machine, kinematics = arm6r
    rng = np.random.default_rng(5)
    e_true = np.zeros(len(machine.parameters))
    for term in machine.error_terms:
        if machine.joint(term.joint).type != "fixed":
            e_true[term.parameter] = rng.uniform(0.1, 1.0) * rng.choice([-1.0, 1.0]) * 1e-3
    limits = np.array([machine.joint(n).limits for n in machine.actuated])
    q = limits[:, 0] + (limits[:, 1] - limits[:, 0]) * rng.random((60, len(limits)))
    readings = (FAR_INSTRUMENT @ kinematics.tool_pose(q, e_true) @ TARGET)[:, :3]  # noise-free: the identification must be exact
    csv_file = tmp_path / "train.csv"
    csv_file.write_text("# arm6r seen by a tracker: m, rad\n" + ",".join([*machine.actuated, "x", "y", "z"]) + "\n"
                        + "".join(",".join(repr(float(v)) for v in (*a, *b)) + "\n" for a, b in zip(q, readings)))
    out = tmp_path / "calibrated"
    status, stdout, _ = kincal(capsys, "calibrate", ARM, csv_file, "--tip", "tool0", "--noise", "15 um", "--out", out)
    assert status == 0 and "27 parameters identified" in stdout
    assert sorted(p.name for p in out.iterdir()) == ["arm6r.urdf", "arm6r_with_frames.urdf", "calibration_offsets.yaml", "experiment.yaml", "frames.yaml", "report.html", "results.json"]
    # the same experiment through kincal run: the same identification
    status, stdout, _ = kincal(capsys, "run", out / "experiment.yaml", "--out", tmp_path / "again")
    assert status == 0
    first, again = (json.loads((folder / "results.json").read_text()) for folder in (out, tmp_path / "again"))
    assert first["kept"] == again["kept"] and first["residuals"] == again["residuals"]
    # a robot program's joint targets, compensated by strategy A (the calibrated URDF in the controller)
    targets = validation_configurations(kinematics, 8, 21)
    trajectory = tmp_path / "joints.csv"
    trajectory.write_text(f"# units: {', '.join(f'{j}=rad' for j in machine.actuated)}\n" + ",".join(machine.actuated) + "\n"
                          + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in targets))
    commands_file = tmp_path / "commands.csv"
    status, _, _ = kincal(capsys, "compensate", out / "experiment.yaml", "--trajectory", trajectory, "--strategy", "A", "--out", commands_file)
    assert status == 0
    rows = [line.split(",") for line in commands_file.read_text().splitlines() if not line.startswith("#")]
    header, values = rows[0], np.array(rows[1:], dtype=float)
    commands = values[:, [header.index(j) for j in machine.actuated]]
    # The instrument sees the robot's base only through its own (unknown) pose, so the robot is calibrated in the
    # registered frame: compensated, the true arm puts the reflector where the *nominal* arm would, placed in the
    # identified instrument frame with the identified target offset. Measured in the instrument's frame:
    serial = first["serial"]
    instrument, target = np.array(serial["instrument_pose"]["matrix"]), np.array(serial["target_pose"]["matrix"])
    wanted = (instrument @ kinematics.tool_pose(targets) @ target)[:, :3, 3]
    seen = lambda configurations: (FAR_INSTRUMENT @ machine_motion(kinematics, configurations, e_true) @ TARGET)[:, :3]  # noqa: E731
    before = np.linalg.norm(seen(targets) - wanted, axis=1).max()
    after = np.linalg.norm(seen(commands) - wanted, axis=1).max()
    assert before > 0.5e-3 and after < 1e-9  # mm before, round-off after
