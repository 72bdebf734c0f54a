"""The documentation's complete examples run as written."""

from __future__ import annotations

import os
import re

import numpy as np
from conftest import DATASETS, REPO, needs_datasets


def python_blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_the_compensation_example_runs(monkeypatch):
    monkeypatch.chdir(REPO)
    (block,) = python_blocks(REPO / "docs" / "compensation.md")
    namespace: dict = {}
    exec(compile(block, "docs/compensation.md", "exec"), namespace)  # noqa: S102 - our own documentation
    assert namespace["commands"].shape == (2, 3)
    assert namespace["d"].shape == (2, 6)
    assert np.abs(namespace["d"][:, :3]).max() > 1e-6  # the torsion's correction is micrometres, not zero
    assert os.path.basename(namespace["identification"].experiment.path) == "paper_experiment.yaml"


def yaml_blocks(path):
    return re.findall(r"```yaml\n(.*?)```", path.read_text(), flags=re.S)


TIAGO = DATASETS / "tiago-mocap"


@needs_datasets
def test_the_postures_example_runs(tmp_path):
    import dataclasses
    import shutil

    from kincal import identify, load_experiment

    (block,) = [b for b in yaml_blocks(REPO / "docs" / "experiment-format.md") if "postures:" in b]
    for name in ("tiago.urdf", "train.csv"):
        shutil.copy(TIAGO / name, tmp_path / name)
    (tmp_path / "tiago_experiment.yaml").write_text(block)
    experiment = load_experiment(tmp_path / "tiago_experiment.yaml")
    assert experiment.machine.tool == "wrist_ft_tool_link" and experiment.cross_validate == 5
    assert experiment.setups[0].instrument.name == "motion_capture" and experiment.setups[0].setup.samples == 37
    result = identify(dataclasses.replace(experiment, cross_validate=None))
    assert [result.lines[k] for k in result.rejected_samples] == [10]  # as the example's comment says


@needs_datasets
def test_the_serial_experiment_shown_is_the_one_calibrate_writes():
    import yaml

    from kincal import SerialOptions
    from kincal.serial.calibration import experiment_document, load_serial

    (block,) = [b for b in yaml_blocks(REPO / "docs" / "serial-calibration.md") if "kincal_experiment" in b]
    shown = yaml.safe_load(block.replace("/work/shared/datasets/tiago-mocap", str(TIAGO.resolve())))
    written = experiment_document(load_serial(TIAGO / "tiago.urdf", "wrist_ft_tool_link"), TIAGO / "train.csv", SerialOptions(cross_validate=5))
    assert shown == yaml.safe_load(yaml.safe_dump(written)), "docs/serial-calibration.md shows another experiment.yaml than kincal calibrate writes"


@needs_datasets
def test_the_serial_python_example_runs(monkeypatch, tmp_path):
    (block,) = python_blocks(REPO / "docs" / "serial-calibration.md")
    assert '"../shared/datasets/tiago-mocap"' in block
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    code = block.replace('"../shared/datasets/tiago-mocap"', repr(str(TIAGO)))
    exec(compile(code, "docs/serial-calibration.md", "exec"), namespace)  # noqa: S102 - our own documentation
    calibration = namespace["calibration"]
    assert calibration.identifiable["kept"] == 14  # registration (9) and the five joint offsets the positions see
    assert round(calibration.identification.training.after["rms"] * 1e3, 3) == 2.876
    assert {path.name for path in namespace["written"]} == {"tiago.urdf", "tiago_with_frames.urdf", "frames.yaml", "calibration_offsets.yaml", "experiment.yaml", "results.json", "report.html"}


def readme_commands() -> list[list[str]]:
    """The ``kincal ...`` commands of the README's "What it does" block, continuation lines joined, comments dropped."""
    block = (REPO / "README.md").read_text().split("## What it does", 1)[1].split("```")[1]
    commands, current = [], ""
    for line in block.splitlines():
        text = line.split("#", 1)[0].rstrip()
        if current and current.endswith("\\"):
            current = current[:-1] + " " + text.strip()
        elif text.startswith("kincal "):
            if current:
                commands.append(current)
            current = text
    commands.append(current)
    return [c.split() for c in commands if c]


def test_the_readme_commands_name_files_that_exist():
    """No placeholder (EXPERIMENT.yaml, POSES.csv, JOINTS.csv): every file a README command reads is shipped or written before."""
    commands = readme_commands()
    assert len(commands) >= 20
    written = set()
    for argv in commands:
        for i, word in enumerate(argv):
            if word.startswith("machines/"):
                assert (REPO / word).is_file(), " ".join(argv)
            elif i and argv[i - 1] == "--out":
                written.add(word.rstrip("/"))
            elif word.endswith((".yaml", ".csv", "/")) and argv[i - 1] not in ("--out", "--report", "--plot") and "/" in word:
                assert word.split("/")[0] in written, f"{word} is read before a command writes it: {' '.join(argv)}"
    assert not re.search(r"\b(EXPERIMENT\.yaml|POSES\.csv|JOINTS\.csv|MEASUREMENTS\.csv)\b", " ".join(" ".join(a) for a in commands))


def test_the_example_trajectories_drive_their_machines(tmp_path):
    """machines/tsai_pkm/circle_yz.csv (tool poses) and machines/arm6r/joints_example.csv (joint targets) as the README uses them."""
    from kincal.commands.cli import main
    from kincal.compensation.trajectory_files import read_trajectory
    from kincal.identification.experiment import load_experiment
    from kincal.model.kinematics import Kinematics
    from kincal.plugin import load_machine

    paper = load_experiment(REPO / "machines" / "tsai_pkm" / "paper_experiment.yaml")
    circle = read_trajectory(REPO / "machines" / "tsai_pkm" / "circle_yz.csv", paper.machine)
    poses = circle.targets(Kinematics(paper.machine)).poses
    assert len(poses) == 51 and np.allclose(poses[:, 0, 3], 0.0)
    radii = np.hypot(poses[:, 1, 3] + 0.03, poses[:, 2, 3] + 0.8)  # the bar's 150 mm about the table ball, the tool ball 30 mm off
    np.testing.assert_allclose(radii, 0.15, atol=1e-6)
    arm = load_machine(REPO / "machines" / "arm6r" / "arm6r.urdf", tool="tool0")
    joints = read_trajectory(REPO / "machines" / "arm6r" / "joints_example.csv", arm)
    assert joints.joints.shape == (10, 6) and not joints.warnings
    out = tmp_path / "calibrated"
    assert main(["calibrate", str(REPO / "machines" / "arm6r" / "arm6r.urdf"), str(REPO / "machines" / "arm6r" / "tracker_example.csv"),
                 "--tip", "tool0", "--noise", "15um", "--out", str(out)]) == 0
    assert main(["predict", str(out / "experiment.yaml"), str(REPO / "machines" / "arm6r" / "joints_example.csv")]) == 0
