"""Predicted positions at new poses with their standard deviation (``kincal predict``, :mod:`kincal.identification.prediction`).

A simulated 6R arm calibrated from 40 postures seen by a far tracker (15 µm per coordinate):
at 300 other postures the predicted positions scatter about the true robot's as their
predicted sigma says; the covariance ``J C J^T`` equals central differences of the full model
and a Monte Carlo of parameter draws from ``C``.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_serial_calibration import ARM, TRACKER, random_postures, realistic_errors, run_cli, simulated, true_readings, write_csv, write_readings

from kincal.commands.predict import PREDICTION_COLUMNS, PREDICTION_MARKER
from kincal.errors import ConfigError
from kincal.identification.prediction import nominal_configurations, predict, prediction_model
from kincal.model.kinematics import Kinematics
from kincal.serial.calibration import calibrate, load_serial


@pytest.fixture(scope="module")
def arm():
    machine = load_serial(ARM, "tool0")
    return machine, Kinematics(machine)


@pytest.fixture(scope="module")
def calibration(arm, tmp_path_factory):
    machine, _ = arm
    errors = realistic_errors(machine)
    folder = tmp_path_factory.mktemp("predict")
    train = write_readings(folder / "train.csv", machine, simulated(arm, 40, 61, errors))
    return errors, train, calibrate(ARM, train, "tool0", TRACKER).identification


def test_predicted_positions_scatter_about_the_true_robot_as_their_sigma_says(arm, calibration):
    machine, kinematics = arm
    errors, _, result = calibration
    q = random_postures(machine, 300, 62)
    prediction = predict(result, joints=q)
    truth = true_readings(kinematics, q, errors)[:, :3, 3]  # the true robot seen by the true tracker, no noise
    z2 = ((prediction.positions - truth) / prediction.sigma) ** 2
    assert 0.5 < np.mean(z2) < 2.0, np.mean(z2)  # 900 chi-square(1) terms: mean 1 within a few percent if sigma is honest
    assert 2e-6 < np.median(prediction.radius) < 50e-6  # µm-level: 40 postures at 15 µm pin the model
    np.testing.assert_allclose(prediction.radius, np.linalg.norm(prediction.sigma, axis=1), rtol=1e-12)
    # at the training postures the prediction is the fit's own model of the readings
    training = predict(result, joints=result.experiment.setups[0].postures.q)
    np.testing.assert_allclose(training.positions.reshape(-1), result.model.readings(result.values()), atol=1e-12)


def test_pose_readings_predict_the_position_of_the_target(arm, tmp_path):
    """A rigid body of markers (full poses): the predicted position is the target's, as honest."""
    machine, kinematics = arm
    errors = realistic_errors(machine)
    train = write_readings(tmp_path / "poses.csv", machine, simulated(arm, 40, 61, errors, full_pose=True))
    result = calibrate(ARM, train, "tool0", TRACKER).identification
    assert result.experiment.setups[0].instrument.name == "motion_capture_pose"
    q = random_postures(machine, 300, 62)
    prediction = predict(result, joints=q)
    truth = true_readings(kinematics, q, errors, full_pose=True)[:, :3, 3]
    assert 0.5 < np.mean(((prediction.positions - truth) / prediction.sigma) ** 2) < 2.0


def test_sigma_is_the_propagation_of_the_covariance_by_central_differences_and_monte_carlo(arm, calibration):
    machine, _ = arm
    _, _, result = calibration
    q = random_postures(machine, 5, 63)
    prediction = predict(result, joints=q)
    model = prediction_model(result, 0, nominal_configurations(result, joints=q))
    kept, values, covariance = result.pruning.kept, result.values(), result.final.covariance
    columns = []
    for j in kept:  # d reading / d e_j by central differences of the full nonlinear model
        step = np.zeros_like(values)
        step[j] = 1e-6 * result.model.parameters[j].tolerance
        columns.append((model.readings(values + step) - model.readings(values - step)) / (2 * step[j]))
    jacobian = np.array(columns).T.reshape(len(q), 3, len(kept))
    # a step of 1e-6 tolerance on readings of about 1 m: the differences' rounding is about 2e-16 m / (1e-6 tol) of each
    # column, some 2e-6 of it relative, so the covariance's small entries can be off by 1e-5 of its largest (1e-6 failed on
    # a rounding-level change of the fit): 2e-5 of the largest entry, still 100 times below a wrong column's effect
    np.testing.assert_allclose(prediction.covariance, jacobian @ covariance @ np.swapaxes(jacobian, 1, 2), rtol=1e-5,
                               atol=2e-5 * np.max(prediction.covariance))
    draws = np.random.default_rng(7).multivariate_normal(values[kept], covariance, size=2000)
    spread = []
    for draw in draws:
        e = values.copy()
        e[kept] = draw
        spread.append(model.readings(e).reshape(-1, 3))
    monte_carlo = np.std(spread, axis=0, ddof=1)
    np.testing.assert_allclose(monte_carlo, prediction.sigma, rtol=0.08)  # 2000 draws: the std of a std is 1.6 %


def test_tool_poses_are_reached_by_the_nominal_inverse_kinematics(arm, calibration):
    machine, kinematics = arm
    _, _, result = calibration
    q = random_postures(machine, 6, 64)
    by_joints = predict(result, joints=q)
    poses = kinematics.tool_pose(q)
    by_poses = predict(result, poses=poses, guess=q + 0.05)  # the inverse kinematics started on the branch of q
    np.testing.assert_allclose(by_poses.positions, by_joints.positions, atol=1e-9)
    np.testing.assert_allclose(by_poses.sigma, by_joints.sigma, rtol=1e-6)
    near = 0.3 * q / np.pi  # from home: a branch of the inverse kinematics, which reaches the nominal pose
    reached = nominal_configurations(result, poses=kinematics.tool_pose(near))
    np.testing.assert_allclose(kinematics.tool_pose(reached), kinematics.tool_pose(near), atol=1e-9)
    with pytest.raises(ConfigError, match="unknown set-up 'tracker/other'; set-ups given by postures: "):
        predict(result, joints=q, setup="tracker/other")
    with pytest.raises(ConfigError, match="give either joint values or tool poses to predict at"):
        predict(result)


@pytest.fixture(scope="module")
def calibrated_folder(arm, calibration, tmp_path_factory):
    _, train, _ = calibration
    out = tmp_path_factory.mktemp("calibrated") / "out"
    from kincal.commands import cli

    assert cli.main(["calibrate", str(ARM), str(train), "--tip", "tool0", "--noise", "15um", "--out", str(out)]) == 0
    return out


def test_kincal_predict_writes_positions_and_sigma(arm, calibration, calibrated_folder, tmp_path, capsys):
    machine, _ = arm
    _, _, result = calibration
    q = random_postures(machine, 4, 65)
    poses = tmp_path / "joints.csv"
    poses.write_text(",".join(machine.actuated) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in q) + "\n")
    out = tmp_path / "predicted.csv"
    status, text, err = run_cli(capsys, "predict", str(calibrated_folder / "experiment.yaml"), str(poses), "--out", str(out))
    assert status == 0, err
    assert "predicted positions in the frame of" in text and "σ µm" in text
    lines = out.read_text().splitlines()
    assert lines[0] == PREDICTION_MARKER
    header = lines.index(",".join(PREDICTION_COLUMNS))
    table = np.array([[float(v) for v in line.split(",")] for line in lines[header + 1:]])
    expected = predict(result, joints=q)  # the experiment re-identified gives the same fit as calibrate's
    np.testing.assert_allclose(table[:, 1:4], expected.positions, atol=1e-9)
    np.testing.assert_allclose(table[:, 4:7], expected.sigma, rtol=1e-4)
    np.testing.assert_allclose(table[:, 8], expected.radius * 1e6, rtol=1e-3)
    status, _, err = run_cli(capsys, "predict", str(calibrated_folder / "experiment.yaml"), str(poses), "--out", str(out))
    assert status == 0, err  # its own file is replaced
    # tool poses (x,y,z,rx,ry,rz), with the joint columns of a command file as the start of the inverse kinematics
    task = result.kinematics.task_coordinates(result.kinematics.tool_pose(q))
    by_pose = tmp_path / "poses.csv"
    by_pose.write_text(",".join([*machine.task, *machine.actuated]) + "\n"
                       + "\n".join(",".join(repr(float(v)) for v in [*t, *row]) for t, row in zip(task, q + 0.01)) + "\n")
    status, text, err = run_cli(capsys, "predict", str(calibrated_folder / "experiment.yaml"), str(by_pose), "--out", str(tmp_path / "p2.csv"))
    assert status == 0, err
    lines = (tmp_path / "p2.csv").read_text().splitlines()
    table = np.array([[float(v) for v in line.split(",")] for line in lines[lines.index(",".join(PREDICTION_COLUMNS)) + 1:]])
    np.testing.assert_allclose(table[:, 1:4], expected.positions, atol=1e-9)


@pytest.mark.parametrize("content, message", [
    ("shoulder_pan_joint,nonsense\n0,1\n", r"kincal: error: .*joints\.csv:1: unexpected column 'nonsense'; expected: x,y,z,rx,ry,rz \(tool poses"),
    ("{joints}\n0,0,abc,0,0,0\n", r"kincal: error: .*joints\.csv:2: column 'elbow_joint': 'abc' is not a number"),
    ("{joints}\n", r"kincal: error: .*joints\.csv: the trajectory has no rows"),
])
def test_a_bad_poses_file_is_one_line(arm, calibrated_folder, tmp_path, capsys, content, message):
    machine, _ = arm
    poses = tmp_path / "joints.csv"
    poses.write_text(content.format(joints=",".join(machine.actuated)))
    status, _, err = run_cli(capsys, "predict", str(calibrated_folder / "experiment.yaml"), str(poses))
    assert status == 2 and len(err.strip().splitlines()) == 1 and __import__("re").match(message, err), err


def test_predict_does_not_overwrite_a_file_it_did_not_write(arm, calibrated_folder, tmp_path, capsys):
    machine, _ = arm
    poses = write_csv(tmp_path / "unused.csv", machine.actuated, np.zeros((1, 6)), np.zeros((1, 3)))
    joints = tmp_path / "joints.csv"
    joints.write_text(",".join(machine.actuated) + "\n" + ",".join(["0.1"] * 6) + "\n")
    status, _, err = run_cli(capsys, "predict", str(calibrated_folder / "experiment.yaml"), str(joints), "--out", str(poses))
    assert status == 2 and "refusing to overwrite a file kincal did not write" in err


def test_kincal_predict_takes_the_fitting_flags(arm, calibrated_folder, tmp_path, capsys):
    """--parameters offsets predicts with the offsets-only fit, as identify with that option does; an old experiment's
    cross_validate is not repeated (predict shows none)."""
    import dataclasses

    import yaml

    from kincal.identification.experiment import load_experiment
    from kincal.identification.pipeline import identify

    machine, _ = arm
    q = random_postures(machine, 3, 66)
    poses = tmp_path / "joints.csv"
    poses.write_text(",".join(machine.actuated) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in q) + "\n")
    old = yaml.safe_load((calibrated_folder / "experiment.yaml").read_text())
    old["fit"]["cross_validate"] = 40  # what kincal 0.1's calibrate --cross-validate 40 wrote
    (tmp_path / "old.yaml").write_text(yaml.safe_dump(old))
    out = tmp_path / "predicted.csv"
    status, text, err = run_cli(capsys, "predict", str(tmp_path / "old.yaml"), str(poses), "--parameters", "offsets", "--out", str(out))
    assert status == 0, err
    lines = out.read_text().splitlines()
    table = np.array([[float(v) for v in line.split(",")] for line in lines[lines.index(",".join(PREDICTION_COLUMNS)) + 1:]])
    experiment = load_experiment(calibrated_folder / "experiment.yaml")
    offsets = identify(dataclasses.replace(experiment, fit=dataclasses.replace(experiment.fit, parameters="offsets")))
    expected = predict(offsets, joints=q)
    np.testing.assert_allclose(table[:, 1:4], expected.positions, atol=1e-9)
    assert not np.allclose(table[:, 1:4], predict(identify(experiment), joints=q).positions, atol=1e-6)  # not the default fit
