"""Compensation: the NC model, strategies A/B/C, residual error, output files, ``kincal compensate``."""

from __future__ import annotations

import dataclasses
import math
import json
import re
from pathlib import Path

import numpy as np
import pytest

from kincal import CompensationError, ConfigError, Kinematics, MeasurementFileError, PoseError, UnknownNameError, load_machine
from kincal.compensation.calibrated_machine import write_calibrated_machine
from kincal.compensation.nc_parameters import read_nc_parameters, write_correction_table, write_nc_parameters
from kincal.compensation.residual_error import (
    compare_strategies,
    pose_errors,
    position_errors,
    validation_configurations,
    validation_poses,
)
from kincal.compensation.strategies import (
    Compensation,
    NcModel,
    compensate,
    correction_table,
    default_extra,
    exact_commands,
    identify_nc_subset,
    machine_motion,
    machine_extended,
    strategy_b,
    strategy_c,
)
from kincal.compensation.trajectory_files import Targets, read_trajectory
from kincal.files.output_files import write_output
from kincal.identification.experiment import load_experiment
from kincal.identification.measurement_model import MeasurementModel
from kincal.identification.pipeline import identify
from kincal.model.spatial import rotation_error
from kincal.model.task_poses import poses_from_task
from kincal.report.plots import curves_for, write_radial_error_plot

MACHINES = Path(__file__).resolve().parent.parent / "machines"

PAPER = MACHINES / "tsai_pkm" / "paper_experiment.yaml"
YZ = "bb/B"  # the paper's circle in the YZ plane (set-up B of the experiment)


def experiment_file(folder: Path, true_errors: dict[str, str], noise: str = "none", name: str = "experiment.yaml") -> Path:
    """The paper's experiment with other true errors (and noise)."""
    text = PAPER.read_text(encoding="utf-8")
    text = text[: text.index("  true_errors:")] + "  true_errors:\n"
    text += "".join(f"    {key}: {value}\n" for key, value in true_errors.items()) + f"  noise: {noise}\n  seed: 3\n"
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def paper():
    """The paper's test case, identified once."""
    return identify(load_experiment(PAPER))


@pytest.fixture(scope="module")
def paper_results(paper):
    """Residuals of none, A, B and C (C with the paper's torsion alone)."""
    return {r.compensation.strategy: r for r in compare_strategies(paper, extra=["back_torsion"])}


@pytest.fixture(scope="module")
def nc_only(tmp_path_factory):
    """Noise-free, with true errors the NC's vector kinematics can represent (ground, platform, actuators)."""
    true = {
        "left_ground_axial": "50 um", "back_ground_axial": "60 um", "right_ground_y": "40 um",
        "left_actuator": "30 um", "right_actuator": "-20 um", "back_actuator": "25 um",
    }
    return identify(load_experiment(experiment_file(tmp_path_factory.mktemp("nc_only"), true)))


@pytest.fixture
def run_cli(monkeypatch):
    """``kincal.commands.cli.main`` with the ``compensate`` command registered (until cli.COMMANDS lists it)."""
    import kincal.commands.cli as cli

    if "compensate" not in cli.COMMANDS:
        monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "compensate"))
    return cli.main


# ----------------------------------------------------------------------------------- exactness


@pytest.mark.parametrize("strategy", ["A", "B"])
def test_nc_representable_errors_are_compensated_exactly(nc_only, strategy):
    compensation = compensate(nc_only, strategy)
    result = compare_strategies(nc_only, strategies=[strategy])[0]
    assert result.compensation.strategy == strategy
    assert max(np.abs(c.values).max() for c in result.circles.values()) < 1e-9
    assert max(np.abs(s.values).max() for s in result.setups.values()) < 1e-9
    assert result.validation_max < 1e-9
    assert np.count_nonzero(compensation.nc_values) > 0


def test_uncompensated_nc_only_errors_are_large(nc_only):
    result = compare_strategies(nc_only, strategies=["none"])[0]
    assert result.validation_max > 20e-6


def _c_case(machine, scale: float):
    nc, extra_values = np.zeros(len(machine.parameters)), np.zeros(len(machine.parameters))
    for name, value in {"left_ground_axial": 50e-6, "back_actuator": 30e-6, "right_ground_z": -40e-6}.items():
        nc[machine.parameter_index(name)] = scale * value
    extra = {"back_torsion": math.radians(0.05), "right_bend_x": math.radians(0.01), "left_ground_spider": 20e-6, "left_torsion": math.radians(-0.03)}
    for name, value in extra.items():
        extra_values[machine.parameter_index(name)] = scale * value
    index = tuple(machine.parameter_index(name) for name in extra)
    return Compensation(machine, "C", nc, index, extra_values)


def test_linear_correction_matches_exact_compensation_to_second_order(tsai):
    machine, kinematics = tsai
    poses = validation_poses(machine, 30, seed=5)
    differences, misses, uncorrected = [], [], []
    for scale in (1.0, 0.5):
        compensation = _c_case(machine, scale)
        truth = compensation.nc_values + compensation.extra_values  # the machine is exactly the NC's extended model
        nc = NcModel(kinematics, compensation)
        q = nc.configurations(poses)
        differences.append(np.abs(q[:, kinematics.actuated_index] - exact_commands(kinematics, poses, truth, guess=q)).max())
        misses.append(position_errors(nc, poses, truth).max())
        uncorrected.append(position_errors(NcModel(kinematics, dataclasses.replace(compensation, strategy="A", extra=(), extra_values=None)), poses, truth).max())
    assert differences[0] / differences[1] == pytest.approx(4.0, rel=0.05)  # halving the errors quarters the difference
    assert misses[0] / misses[1] == pytest.approx(4.0, rel=0.05)
    assert uncorrected[0] / uncorrected[1] == pytest.approx(2.0, rel=0.05)  # without C the miss is first order
    assert misses[0] < 1e-3 * uncorrected[0]


def offsets_only_nc(machine):
    """The machine with a controller that holds the joint offsets only (``nc: true`` on ``*_offset``)."""
    parameters = tuple(dataclasses.replace(p, nc=p.name.endswith("_offset")) for p in machine.parameters)
    return dataclasses.replace(machine, parameters=parameters)


def test_linear_correction_on_a_serial_arm_with_rotations(arm6r):
    """Generic: a 6R arm commands the tool's orientation too; the corrected target turns by exp(-[d_θ]x)."""
    from kincal.model.spatial import rotation_error

    machine, kinematics = arm6r
    machine = offsets_only_nc(machine)  # a bare URDF's NC holds every ES: C needs ES outside it
    q = np.array([[0.3, -1.2, 1.5, -1.0, 1.2, 0.4], [1.0, -0.8, 1.2, -1.6, -1.3, 0.2], [-0.5, -1.5, 2.0, -0.7, 0.9, 1.0]])
    poses = kinematics.tool_pose(q)
    index = tuple(i for i in range(0, len(machine.parameters), 5) if not machine.parameters[i].nc)
    base = np.zeros(len(machine.parameters))
    base[list(index)] = np.random.default_rng(3).normal(0.0, 1e-4, len(index))
    misses = []
    for scale in (1.0, 0.5):
        e = scale * base
        nc = NcModel(kinematics, Compensation(machine, "C", np.zeros(len(e)), index, e))
        tool = kinematics.tool_pose(nc.configurations(poses, guess=q), e)
        misses.append(max(np.abs(tool[:, :3, 3] - poses[:, :3, 3]).max(), np.abs(rotation_error(poses[:, :3, :3], tool[:, :3, :3])).max()))
        q_nc = nc.nominal_configurations(poses, guess=q)
        assert np.abs(np.array(nc.correction_function()(q_nc.T)).T - nc.correction(poses, q_nc)).max() < 1e-15
    assert misses[0] / misses[1] == pytest.approx(4.0, rel=0.05)
    assert misses[0] < 1e-3 * np.abs(kinematics.tool_pose(q, base)[:, :3, 3] - poses[:, :3, 3]).max()


def test_correction_function_and_table_match_the_correction(tsai):
    machine, kinematics = tsai
    nc = NcModel(kinematics, _c_case(machine, 1.0))
    poses = validation_poses(machine, 6, seed=2)
    q = nc.nominal_configurations(poses)
    direct = nc.correction(poses, q)
    function = nc.correction_function()
    assert function.name_in() == ["q"] and function.name_out() == ["d"]
    assert np.abs(np.array(function(q.T)).T - direct).max() < 1e-15
    table = correction_table(nc, (4, 4, 5))
    assert np.array_equal(table.values.reshape(-1, 3), nc.correction(poses_from_task(machine.task, table.nodes))[:, :3])
    inside = kinematics.task_coordinates(poses)
    error = np.abs(table.interpolate(inside) - direct[:, :3]).max()
    assert error < 0.05 * np.abs(direct[:, :3]).max()


def test_compensating_twice_changes_nothing(paper, tmp_path, run_cli):
    """The commands of an already-compensated plan (its command file read back as a trajectory) are the same."""
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n0.1,0.05,-1.0\n-0.19,0.19,-0.52\n0.05,-0.1,-1.2\n", encoding="utf-8")
    first, second = tmp_path / "first.csv", tmp_path / "second.csv"
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(first), "--extra", "back_torsion",
                 "--nc-parameters", str(tmp_path / "nc.yaml")]) == 0
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(first), "--out", str(second), "--extra", "back_torsion"]) == 0
    rows = [line for line in first.read_text().splitlines() if not line.startswith("#")]
    again = [line for line in second.read_text().splitlines() if not line.startswith("#")]
    assert rows == again and len(rows) == 5
    # the NC parameter file, read back, drives the NC to the same commands
    machine = paper.experiment.machine
    compensation = read_nc_parameters(tmp_path / "nc.yaml", machine)
    poses = read_trajectory(trajectory, machine).poses(machine)
    commands = NcModel(paper.kinematics, compensation).commands(poses)
    written = np.array([[float(v) for v in row.split(",")[4:7]] for row in rows[1:]])
    assert np.array_equal(commands, written)
    original = strategy_c(paper, ["back_torsion"])
    assert np.array_equal(NcModel(paper.kinematics, original).commands(poses), commands)


# ----------------------------------------------------------------------------------- the paper's case


def test_paper_ordering_on_the_yz_circle_and_validation(paper_results):
    circle = {s: paper_results[s].circles[YZ].peak_to_valley for s in ("none", "A", "B", "C")}
    # A corrects ES 3 and 7, which move the tool only along x on this circle (x = 0): no better, no worse
    assert circle["A"] <= circle["none"] + 1e-8
    assert circle["A"] > circle["B"] > circle["C"]
    assert circle["C"] < 1e-6  # ES 22 (the bend) has no effect on the plane x = 0; ES 33 is corrected
    validation = [paper_results[s].validation_rms for s in ("none", "A", "B", "C")]
    assert validation == sorted(validation, reverse=True) and len(set(validation)) == 4


def test_strategy_a_writes_only_the_nc_values(paper):
    compensation = compensate(paper, "A")
    machine = paper.experiment.machine
    names = {machine.parameters[i].name for i in np.flatnonzero(np.abs(compensation.nc_values) > 1e-9)}
    assert names == {"left_ground_axial", "back_ground_axial"}
    assert compensation.nc_values[machine.parameter_index("left_ground_axial")] == pytest.approx(50e-6, rel=1e-6)


def test_strategy_a_file_holds_every_nc_parameter_of_the_identification(example_result, tmp_path):
    """The rotary delta (probe and ball bar): strategy A's NC file lists each ``nc: true`` ES, in the machine's order, with its identified value.

    The values are looked up by name in the identification and read back from the YAML text
    (written exactly, so equal); the delta's NC model ends with ``c_rod2_length``, identified at
    its injected 80 µm, so a file that dropped the last parameter would not hold it.
    """
    identification = example_result(MACHINES / "delta_3ruu" / "probe_ballbar_experiment.yaml")
    machine = identification.experiment.machine
    identified = dict(zip((p.name for p in identification.experiment.parameters), identification.values()))
    nc_names = [p.name for p in machine.parameters if p.nc]
    assert nc_names[-1] == "c_rod2_length" and identified["c_rod2_length"] == pytest.approx(80e-6, rel=1e-6)
    path = tmp_path / "nc.yaml"
    write_nc_parameters(path, compensate(identification, "A", shrink=False), "probe_ballbar_experiment.yaml")  # the raw values
    entries = __import__("yaml").safe_load(path.read_text(encoding="utf-8"))["parameters"]
    assert [e["name"] for e in entries] == nc_names
    assert {e["name"]: e["value"] for e in entries} == {name: identified[name] for name in nc_names}
    assert sum(abs(identified[name]) > 1e-6 for name in nc_names) == 10  # the injected endstops, tower angle, radius and six rods
    shrunk = compensate(identification, "A")  # the posterior mean: every nc parameter still written, the determined ones as identified
    write_nc_parameters(path, shrunk, "probe_ballbar_experiment.yaml")
    entries = __import__("yaml").safe_load(path.read_text(encoding="utf-8"))["parameters"]
    assert [e["name"] for e in entries] == nc_names
    assert all(e["value"] == pytest.approx(identified[e["name"]], rel=1e-6, abs=1e-9) for e in entries)
    assert np.array_equal(read_nc_parameters(path, machine).nc_values, shrunk.nc_values)


def test_strategy_b_fits_only_nc_parameters(paper):
    restricted = identify_nc_subset(paper)
    machine = paper.experiment.machine
    n_machine = len(machine.parameters)
    assert all(machine.parameters[j].nc for j in restricted.pruning.kept)
    free = identify_nc_subset(paper, free_instrument_errors=True)
    assert any(j >= n_machine for j in free.pruning.kept)
    # fitted freely, the ball bar's own ES absorb a translation that the NC then wrongly applies (raw values)
    held, loose = (compare_strategies(paper, strategies=["B"], free_instrument_errors=f, shrink=False)[0] for f in (False, True))
    assert loose.circles[YZ].peak_to_valley > 10 * held.circles[YZ].peak_to_valley
    # the posterior mean leaves out the ill-determined translation: the free fit is then as good as the held one
    held, loose = (compare_strategies(paper, strategies=["B"], free_instrument_errors=f)[0] for f in (False, True))
    assert loose.circles[YZ].peak_to_valley < 1.1 * held.circles[YZ].peak_to_valley
    assert strategy_b(paper, restricted).fit is restricted


def test_plot_of_the_four_curves(paper_results, tmp_path):
    path = write_radial_error_plot(tmp_path / "yz.png", curves_for(list(paper_results.values()), YZ), "YZ circle")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["yz.png"]
    with pytest.raises(CompensationError, match="unknown circle 'bb/Q'; available: bb/A, bb/B, bb/C"):
        curves_for(list(paper_results.values()), "bb/Q")


# ----------------------------------------------------------------------------------- files


def test_nc_parameter_file_round_trip_and_bad_files(paper, tmp_path):
    machine = paper.experiment.machine
    compensation = strategy_c(paper, ["back_torsion", "right_bend_x"])
    path = tmp_path / "nc.yaml"
    write_nc_parameters(path, compensation, "paper_experiment.yaml", "table.csv")
    back = read_nc_parameters(path, machine)
    assert back.strategy == "C" and back.extra_names == ("back_torsion", "right_bend_x")
    assert np.array_equal(back.nc_values, compensation.nc_values) and np.array_equal(back.extra_values, compensation.extra_values)
    text = path.read_text()
    for old, new, error, message in [
        ("name: left_ground_y,", "name: left_ground_w,", UnknownNameError, "unknown error source 'left_ground_w' \\(did you mean 'left_ground_z', 'left_ground_y' or 'left_ground_axial'\\?\\); available: left_ground_y"),
        ("name: left_ground_y, index: 1, unit: m", "name: left_torsion, index: 15, unit: rad", CompensationError, "'left_torsion' is not in the NC model"),
        ("machine: tsai_pkm", "machine: arm6r", ConfigError, "the file is for machine 'arm6r'"),
        ("  - {name: left_ground_y, index: 1, unit: m, value: ", "  - {name: left_ground_y, index: 1, unit: rad, value: ", ConfigError, "'left_ground_y' is in m"),
        ("name: back_torsion, index: 33, unit: rad", "name: back_actuator, index: 29, unit: m", CompensationError, "'back_actuator' is already in the NC model"),
        ("name: left_ground_y, index: 1,", "name: left_ground_y, index: 2,", ConfigError, "'left_ground_y' has index 1 in the machine, the file says 2"),
    ]:
        assert old in text
        bad = tmp_path / "bad.yaml"
        bad.write_text(text.replace(old, new, 1))
        with pytest.raises(error, match=message):
            read_nc_parameters(bad, machine)
    truncated = "\n".join(line for line in text.splitlines() if "left_ground_z" not in line)
    bad.write_text(truncated)
    with pytest.raises(ConfigError, match="missing nc parameter 'left_ground_z'"):
        read_nc_parameters(bad, machine)


def test_correction_table_file(tsai, tmp_path):
    machine, kinematics = tsai
    compensation = _c_case(machine, 1.0)
    table = correction_table(NcModel(kinematics, compensation), (3, 3, 4))
    path = tmp_path / "table.csv"
    write_correction_table(path, table, compensation)
    lines = path.read_text().splitlines()
    assert lines[0] == "# kincal correction table"
    rows = [line for line in lines if not line.startswith("#")]
    assert rows[0] == "x,y,z,d_x,d_y,d_z" and len(rows) == 1 + 36
    values = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    assert np.array_equal(values[:, :3], table.nodes) and np.array_equal(values[:, 3:], table.values.reshape(-1, 3))


def test_atomic_write_keeps_foreign_files_and_leaves_nothing_half_written(tmp_path, monkeypatch):
    foreign = tmp_path / "commands.csv"
    foreign.write_text("x,y,z\n1,2,3\n")
    with pytest.raises(CompensationError, match="refusing to overwrite a file kincal did not write"):
        write_output(foreign, "# kincal compensated commands\n", "# kincal compensated commands", error=CompensationError)
    assert foreign.read_text() == "x,y,z\n1,2,3\n"
    target = tmp_path / "nc.yaml"
    target.write_text("# kincal NC parameters\nold\n")

    def failing_replace(source, destination):
        raise OSError("disk full")

    monkeypatch.setattr("kincal.files.atomic.os.replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        write_output(target, "# kincal NC parameters\nnew\n", "# kincal NC parameters", error=CompensationError)
    assert target.read_text() == "# kincal NC parameters\nold\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["commands.csv", "nc.yaml"]


def test_calibrated_machine_reproduces_the_true_readings_within_noise(tmp_path):
    true = {"left_ground_axial": "50 um", "back_ground_axial": "60 um", "right_bend_x": "0.01 deg", "back_torsion": "0.05 deg"}
    identification = identify(load_experiment(experiment_file(tmp_path, true, noise="datasheet")))
    machine = identification.experiment.machine
    path = write_calibrated_machine(tmp_path / "calibrated", machine, identification.values(), note="test")
    assert path.name == "tsai_pkm_calibrated.yaml" and (tmp_path / "calibrated" / "tsai_pkm_calibrated.urdf").is_file()
    calibrated = load_machine(path)
    assert calibrated.name == "tsai_pkm_calibrated" and calibrated.parameter_names == machine.parameter_names
    kinematics = Kinematics(calibrated)
    model = MeasurementModel(kinematics, identification.model.setups, identification.experiment.parameters)
    e = np.zeros(len(identification.experiment.parameters))
    e[kinematics.n_e :] = identification.values()[kinematics.n_e :]  # the calibrated machine has no errors left; the bar keeps its own
    readings = model.readings(e)
    sigma = identification.sigma
    noise_free = identification.model.readings(identification.true_values)
    assert np.abs(readings - noise_free).max() < 3 * sigma.max()
    assert np.sqrt(np.mean((readings - identification.observed) ** 2)) < 1.5 * sigma.max()
    # writing again replaces kincal's own files; a foreign file is refused
    write_calibrated_machine(tmp_path / "calibrated", machine, identification.values())
    (tmp_path / "calibrated" / "tsai_pkm_calibrated.urdf").write_text("<robot name='mine'/>\n")
    with pytest.raises(CompensationError, match="refusing to overwrite"):
        write_calibrated_machine(tmp_path / "calibrated", machine, identification.values())


# ----------------------------------------------------------------------------------- bad input


def test_extra_error_sources_are_checked(paper):
    with pytest.raises(UnknownNameError, match="unknown machine error source 'back_twist'; available: left_ground_spider, .*back_torsion"):
        strategy_c(paper, ["back_twist"])
    with pytest.raises(UnknownNameError, match="unknown machine error source 'bb_length'"):
        strategy_c(paper, ["bb_length"])
    with pytest.raises(CompensationError, match="extra error source 'left_ground_axial' is already in the NC model"):
        strategy_c(paper, ["left_ground_axial"])
    with pytest.raises(CompensationError, match="extra error source 'left_bend_y' was not identified \\(unobservable"):
        strategy_c(paper, ["left_bend_y"])
    with pytest.raises(CompensationError, match="extra error sources are for strategy C, not A"):
        compensate(paper, "A", ["back_torsion"])
    with pytest.raises(CompensationError, match="unknown strategy 'D'; available: none, A, B, C"):
        compensate(paper, "D")


def test_nc_model_block_of_the_machine(tsai):
    machine, _ = tsai
    assert machine_extended(machine) == ("back_torsion",)  # the bundled machine follows the paper
    assert machine_extended(dataclasses.replace(machine, nc_model={})) is None
    with pytest.raises(ConfigError, match="unknown key 'extend'; accepted: extended"):
        machine_extended(dataclasses.replace(machine, nc_model={"extend": ["back_torsion"]}))
    with pytest.raises(UnknownNameError, match="unknown machine error source 'torsion'"):
        machine_extended(dataclasses.replace(machine, nc_model={"extended": ["torsion"]}))
    with pytest.raises(CompensationError, match="'back_actuator' is already in the NC model"):
        machine_extended(dataclasses.replace(machine, nc_model={"extended": ["back_actuator"]}))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("x,y\n0,0\n", r"poses.csv:1: missing column 'z'; expected: x,y,z"),
        ("x,y,z,w\n0,0,-0.9,1\n", r"poses.csv:1: unexpected column 'w'"),
        ("x,y,left_q\n0,0,0.9\n", r"poses.csv:1: the header mixes task coordinates \(x,y\) and joint names \(left_q\); expected: x,y,z \(tool poses, m\) "
         r"or left_q,right_q,back_q \(joint targets, m\), and optionally sample"),
        ("left_q,right_q,back_q\n0.9,0.9,nan\n", r"poses.csv:2: column 'back_q': 'nan' is not a finite number"),
        ("# header\nx,y,z\n0,0,-0.9\n0,nan,-0.9\n", r"poses.csv:4: column 'y': 'nan' is not a finite number"),
        ("x,y,z\n0,0,-0.9\n0,0.1\n", r"poses.csv:3: row has 2 fields"),
        ("x,y,z\n", r"poses.csv: the trajectory has no rows"),
        ("x,y,z\n0,0,-0.9\n0.1,0.0,-0.9\n0.0,0.5,-0.9\n", r"poses.csv:4: sample 2: target \(0, 0.5, -0.9\) \(x, y, z\) is outside the workspace"),
    ],
)
def test_bad_trajectories_are_named_and_nothing_is_written(tmp_path, capsys, content, message, run_cli):
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text(content, encoding="utf-8")
    out, nc_file = tmp_path / "commands.csv", tmp_path / "nc.yaml"
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(out), "--nc-parameters", str(nc_file)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("kincal: error: ") and error.count("\n") == 1
    assert re.search(message, error), error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["poses.csv"]


def test_trajectory_reader_errors_are_typed(tsai, tmp_path):
    machine, _ = tsai
    path = tmp_path / "poses.csv"
    path.write_text("x,y,z\n0,inf,-0.9\n", encoding="utf-8")
    with pytest.raises(MeasurementFileError, match="poses.csv:2: column 'y': 'inf' is not a finite number"):
        read_trajectory(path, machine)


def test_cli_rejects_bad_options(tmp_path, capsys, run_cli):
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n", encoding="utf-8")
    out = tmp_path / "commands.csv"
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(out), "--strategy", "A", "--extra", "back_torsion"]) == 2
    assert "--extra is for strategy C, not A" in capsys.readouterr().err
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(out), "--extra", "back_twist"]) == 2
    assert "unknown machine error source 'back_twist'; available: " in capsys.readouterr().err
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(trajectory)]) == 2
    assert "--out is the trajectory itself" in capsys.readouterr().err
    foreign = tmp_path / "mine.csv"
    foreign.write_text("a,b\n")
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(foreign)]) == 2
    assert "mine.csv: refusing to overwrite a file kincal did not write" in capsys.readouterr().err
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(out), "--plot", str(tmp_path / "p.pdf")]) == 2
    assert "the plot is a PNG" in capsys.readouterr().err
    assert foreign.read_text() == "a,b\n"
    assert not out.exists()


def test_cli_writes_every_output(tmp_path, capsys, run_cli):
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n0.1,0.05,-1.0\n", encoding="utf-8")
    argv = ["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(tmp_path / "commands.csv"), "--extra", "back_torsion",
            "--nc-parameters", str(tmp_path / "nc.yaml"), "--table", str(tmp_path / "table.csv"), "--table-shape", "3", "3", "3",
            "--calibrated-machine", str(tmp_path / "machine"), "--residuals", "--plot", str(tmp_path / "yz.png"), "--circle", YZ]
    assert run_cli(argv) == 0
    printed = capsys.readouterr().out
    assert "C (back_torsion)" in printed and "validation rms/max" in printed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["commands.csv", "machine", "nc.yaml", "poses.csv", "table.csv", "yz.png"]
    assert "table: table.csv" in (tmp_path / "nc.yaml").read_text()


def test_cli_from_measured_files(tmp_path, capsys, run_cli):
    assert run_cli(["run", str(PAPER), "--out", str(tmp_path / "run")]) == 0
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n0.1,0.05,-1.0\n", encoding="utf-8")
    measured = ["compensate", str(PAPER), "--measurements", str(tmp_path / "run" / "measurements"), "--trajectory", str(trajectory),
                "--extra", "back_torsion"]
    assert run_cli([*measured, "--out", str(tmp_path / "measured.csv")]) == 0
    assert run_cli(["compensate", str(PAPER), "--trajectory", str(trajectory), "--extra", "back_torsion", "--out", str(tmp_path / "simulated.csv")]) == 0
    capsys.readouterr()

    def commands(name: str) -> np.ndarray:
        rows = [line for line in (tmp_path / name).read_text().splitlines() if not line.startswith("#")][1:]
        return np.array([[float(v) for v in row.split(",")[4:7]] for row in rows])

    assert np.abs(commands("measured.csv") - commands("simulated.csv")).max() < 1e-12
    assert run_cli([*measured, "--out", str(tmp_path / "again.csv"), "--residuals"]) == 2
    assert "the residual after compensation needs the true machine" in capsys.readouterr().err
    assert not (tmp_path / "again.csv").exists()


# ----------------------------------------------------------------------------------- a serial robot (bare URDF), joint targets

ARM = MACHINES / "arm6r" / "arm6r.urdf"
ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
ARM_TRUE = {  # a few joint-origin and offset errors of a UR5-sized arm: 0.65 mm at the flange at most
    "shoulder_pan_joint_offset": "0.3 mrad", "shoulder_lift_joint_offset": "0.5 mrad", "elbow_joint_tx": "200 um",
    "elbow_joint_ry": "0.3 mrad", "wrist_1_joint_tz": "150 um", "wrist_1_joint_offset": "-0.4 mrad",
    "wrist_2_joint_rx": "0.2 mrad", "wrist_3_joint_ty": "80 um",
}


ARM_CALIBRATION_BOX = ([-0.8, -0.9, 0.3, -1.0, 0.3, -1.0], [0.8, 0.1, 1.3, 1.0, 1.3, 1.0])
"""The joint ranges (rad) of the tracker points: the elbow bent, near enough to home for its inverse kinematics."""


def arm_configurations(kinematics: Kinematics, count: int, seed: int) -> np.ndarray:
    """Joint values (count, 6) within the arm's limits, away from its singularities (as a robot program's)."""
    return validation_configurations(kinematics, count, seed)


def arm_experiment(folder: Path, kinematics: Kinematics, noise: str = "none") -> Path:
    """A laser-tracker experiment on the bare arm6r URDF: the reflector on the flange and 10 cm off it.

    The tracker points are nominal tool poses ``[x, y, z, roll, pitch, yaw]`` of joint values with
    the elbow bent. The pipeline commands them by inverse kinematics from the stretched home,
    which fails on some (the 6R weakness compensation avoids by starting at the joint targets):
    those are left out.
    """
    from scipy.spatial.transform import Rotation

    q = np.random.default_rng(7).uniform(*ARM_CALIBRATION_BOX, (60, 6))
    poses = kinematics.tool_pose(q)
    while True:  # the batch as the pipeline solves it
        try:
            kinematics.solve_inverse(poses)
            break
        except PoseError as error:
            poses = np.delete(poses, error.sample, axis=0)
    rpy = Rotation.from_matrix(poses[:, :3, :3]).as_euler("xyz")  # R = Rz(yaw) Ry(pitch) Rx(roll), as URDF
    points = "".join(f"          - [{', '.join(repr(float(v)) for v in (*p[:3, 3], *a))}]\n" for p, a in zip(poses, rpy))
    setups = "".join(
        f"      - label: {label}\n        tracker_position: [2.0, 0.5, 0.3]\n        reflector: {reflector}\n        points:\n{points}"
        for label, reflector in (("flange", "[0, 0, 0]"), ("offset", "[0.08, 0.05, 0.03]"))
    )
    true = "".join(f"    {name}: {value}\n" for name, value in ARM_TRUE.items())
    text = (
        f"kincal_experiment: 1\nmachine: {ARM}\ninstruments:\n  - label: lt\n    type: laser_tracker\n    errors: shared\n"
        f"    setups:\n{setups}eij: {{method: exact}}\nsolver: {{method: nonlinear}}\n"
        f"simulation:\n  true_errors:\n{true}  noise: {noise}\n  seed: 2\n"
    )
    path = folder / f"arm_{noise}.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def joint_trajectory(path: Path, q: np.ndarray) -> Path:
    """A joint-target trajectory CSV (rad), as a robot program writes it."""
    rows = "".join(f"{k},{','.join(repr(float(v)) for v in row)}\n" for k, row in enumerate(q))
    path.write_text(f"# joint targets of arm6r\n# units: {', '.join(f'{j}=rad' for j in ARM_JOINTS)}\nsample,{','.join(ARM_JOINTS)}\n{rows}")
    return path


@pytest.fixture(scope="module")
def arm_identified(arm6r, tmp_path_factory):
    """The arm's tracker experiment, identified (noise-free), with its folder."""
    folder = tmp_path_factory.mktemp("arm")
    return identify(load_experiment(arm_experiment(folder, arm6r[1])), kinematics=arm6r[1]), folder


def true_pose_error(kinematics: Kinematics, commands: np.ndarray, targets: np.ndarray, e_true: np.ndarray) -> tuple[float, float]:
    """Largest position (m) and rotation (rad) error of the true machine's tool against the targets."""
    actual = machine_motion(kinematics, commands, e_true)
    position = np.linalg.norm(actual[:, :3, 3] - targets[:, :3, 3], axis=1)
    rotation = np.linalg.norm(rotation_error(targets[:, :3, :3], actual[:, :3, :3]), axis=1)
    return float(position.max()), float(rotation.max())


def test_a_bare_urdf_nc_holds_every_default_error_source(arm6r, arm_identified):
    """The NC of a robot is a controller running the calibrated URDF: every joint-origin component and offset."""
    machine, _ = arm6r
    assert all(p.nc for p in machine.parameters) and len(machine.parameters) == 6 * 7 + 6
    identification, _ = arm_identified
    assert default_extra(identification) == ()
    a, c = compensate(identification, "A"), compensate(identification, "C")
    assert c.strategy == "C" and c.extra == () and c.label == "C (= A: no extra ES)"
    assert np.array_equal(a.nc_values, c.nc_values)
    n = len(machine.parameters)
    assert np.array_equal(compensate(identification, "A", shrink=False).nc_values, identification.values()[:n])  # every identified machine ES
    # noise-free, the posterior mean differs from the raw values by round-off only (values of 1e-17 m are left out)
    assert np.abs(a.nc_values - identification.values()[:n]).max() < 1e-9 * np.abs(identification.values()[:n]).max()
    assert np.count_nonzero(np.abs(a.nc_values) > 1e-9) == np.count_nonzero(np.abs(identification.values()[:n]) > 1e-9) > 0


@pytest.mark.parametrize("strategy", ["A", "C"])
def test_joint_targets_are_compensated_on_the_true_arm(arm6r, arm_identified, tmp_path, strategy):
    machine, kinematics = arm6r
    identification, _ = arm_identified
    e_true = identification.true_values[: kinematics.n_e]
    q = arm_configurations(kinematics, 30, seed=11)
    trajectory = read_trajectory(joint_trajectory(tmp_path / "joints.csv", q), machine)
    assert trajectory.form == "joint" and np.array_equal(trajectory.joints, q) and trajectory.lines[0] == 4
    targets = trajectory.targets(kinematics)
    assert np.array_equal(targets.poses, kinematics.tool_pose(q)) and np.array_equal(targets.guess, q)
    # the robot program's own commands (the targets) on the true arm: the uncompensated error
    before = true_pose_error(kinematics, q, targets.poses, e_true)
    assert 0.3e-3 < before[0] < 2e-3 and before[1] > 0.3e-3
    nc = NcModel(kinematics, compensate(identification, strategy))
    configurations, d = nc.plan(targets.poses, targets.guess)
    assert not d.any()
    commands = configurations[:, kinematics.actuated_index]
    after = true_pose_error(kinematics, commands, targets.poses, e_true)
    # noise-free, the identified model is the true arm's in another parametrisation: round-off is left
    assert after[0] < 1e-9 and after[1] < 1e-9
    assert 1e-4 < np.abs(commands - q).max() < 5e-3  # corrections of the size of the errors (rad)
    # the same through the residual-error API
    residual = pose_errors(nc, targets, e_true)
    assert residual.position_max < 1e-9 and residual.rotation_max < 1e-9


def test_joint_targets_do_not_depend_on_inverse_kinematics_from_home(arm6r, arm_identified):
    """From the stretched home, Newton fails on most of these targets or lands on another branch; from the targets, never."""
    machine, kinematics = arm6r
    identification, _ = arm_identified
    q = arm_configurations(kinematics, 30, seed=11)
    poses = kinematics.tool_pose(q)
    reached = 0
    for k in range(len(q)):
        try:
            reached += np.abs(kinematics.solve_inverse(poses[k : k + 1]) - q[k]).max() < 1e-9
        except PoseError:
            pass
    assert reached < len(q) // 2
    nc = NcModel(kinematics, compensate(identification, "A"))
    assert np.abs(nc.commands(poses, guess=q) - q).max() < 5e-3  # the targets' own branch


def test_noisy_tracker_calibration_still_compensates_the_arm(arm6r, tmp_path):
    """With the tracker's datasheet noise: 15 µm left of 0.75 mm among the tracker's poses (at most), more outside them."""
    machine, kinematics = arm6r
    identification = identify(load_experiment(arm_experiment(tmp_path, kinematics, noise="datasheet")), kinematics=kinematics)
    q = np.random.default_rng(12).uniform(*ARM_CALIBRATION_BOX, (50, 6))
    targets = Targets(kinematics.tool_pose(q), np.zeros((50, 6)), q)
    results = {r.compensation.strategy: r for r in compare_strategies(identification, ["none", "A", "C"], validation=50, targets=targets)}
    before, after = results["none"].targets, results["A"].targets
    assert before.position_max > 0.5e-3
    assert after.position_max < 0.05 * before.position_max
    assert np.array_equal(results["C"].targets.position, after.position)
    # the validation poses span the joint limits, far outside the tracker's points: the identification extrapolates
    assert results["A"].validation_rms < 0.25 * results["none"].validation_rms


def test_an_offsets_only_controller_needs_the_extended_kinematics(arm6r, arm_identified):
    """The other NC model: a controller whose kinematics hold the joint offsets only; C corrects the rest to second order."""
    machine, kinematics = arm6r
    identification, _ = arm_identified
    e_true = identification.true_values[: kinematics.n_e]
    offsets = offsets_only_nc(machine)
    values = identification.values()[: kinematics.n_e]
    nc_values = np.where([p.nc for p in offsets.parameters], values, 0.0)
    extra = tuple(int(i) for i in np.flatnonzero(values) if not offsets.parameters[i].nc)
    q = arm_configurations(kinematics, 30, seed=11)
    poses = kinematics.tool_pose(q)
    errors = {}
    for compensation in (Compensation(offsets, "A", nc_values), Compensation(offsets, "C", nc_values, extra, np.where(nc_values, 0.0, values))):
        errors[compensation.strategy] = true_pose_error(kinematics, NcModel(kinematics, compensation).commands(poses, guess=q), poses, e_true)
    before = true_pose_error(kinematics, q, poses, e_true)
    # the identification put the offsets into the equivalent origin rotations rz, so A with offsets alone corrects little
    assert errors["A"][0] > 0.5 * before[0]
    assert errors["C"][0] < 0.02 * before[0] and errors["C"][1] < 0.02 * before[1]  # second order: µm, not nm


def test_cli_compensates_a_joint_trajectory(arm6r, arm_identified, tmp_path, capsys, run_cli):
    machine, kinematics = arm6r
    identification, folder = arm_identified
    experiment = folder / "arm_none.yaml"
    q = arm_configurations(kinematics, 6, seed=13)
    trajectory = joint_trajectory(tmp_path / "joints.csv", q)
    out = tmp_path / "cmds.csv"
    assert run_cli(["compensate", str(experiment), "--trajectory", str(trajectory), "--strategy", "A", "--out", str(out)]) == 0
    assert "strategy  A: 6 poses" in capsys.readouterr().out
    text = out.read_text()
    assert "# trajectory: joints.csv (joint targets: the target is the nominal tool pose at those joint values)" in text
    header, *rows = [line for line in text.splitlines() if not line.startswith("#")]
    assert header == "sample,x,y,z,rx,ry,rz," + ",".join(ARM_JOINTS) + ",d_x,d_y,d_z,d_rx,d_ry,d_rz"
    values = np.array([[float(v) for v in row.split(",")] for row in rows])
    poses = kinematics.tool_pose(q)
    assert np.array_equal(values[:, 1:7], kinematics.task_coordinates(poses))  # the nominal tool poses of the targets
    commands, d = values[:, 7:13], values[:, 13:]
    expected = NcModel(kinematics, compensate(identification, "A")).commands(poses, guess=q)
    assert np.abs((commands - q) - (expected - q)).max() < 1e-12 and np.abs(commands - q).max() > 1e-4
    assert not d.any()
    e_true = identification.true_values[: kinematics.n_e]
    assert true_pose_error(kinematics, commands, poses, e_true)[0] < 1e-9
    # C has nothing outside the NC model: the same commands; --residuals reports the trajectory
    again = tmp_path / "cmds_c.csv"
    assert run_cli(["compensate", str(experiment), "--trajectory", str(trajectory), "--strategy", "C", "--out", str(again), "--residuals"]) == 0
    printed = capsys.readouterr().out
    assert "C (= A: no extra ES)" in printed and "trajectory rms/max" in printed
    assert "# strategy: C (no error source outside the NC model: as A)" in again.read_text()
    rows_c = [line for line in again.read_text().splitlines() if not line.startswith("#")]
    assert rows_c[1:] == rows
    # the command file read back is a trajectory of tool poses; its commands keep Newton on the targets' branch
    back = read_trajectory(out, machine)
    assert back.form == "task" and np.array_equal(back.commands, commands)
    third = tmp_path / "cmds_again.csv"
    assert run_cli(["compensate", str(experiment), "--trajectory", str(out), "--strategy", "A", "--out", str(third)]) == 0
    values_3 = np.array([[float(v) for v in row.split(",")] for row in [line for line in third.read_text().splitlines() if not line.startswith("#")][1:]])
    assert np.abs(values_3 - values).max() < 1e-12


def test_the_joint_form_on_a_parallel_machine(tsai, tmp_path):
    """Joint targets of a PKM: the nominal forward kinematics (loop closures solved) gives the targets."""
    machine, kinematics = tsai
    poses = validation_poses(machine, 5, seed=4)
    a = kinematics.solve_inverse(poses)[:, kinematics.actuated_index]
    path = tmp_path / "joints.csv"
    path.write_text("left_q,right_q,back_q\n" + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in a))
    targets = read_trajectory(path, machine).targets(kinematics)
    assert np.abs(targets.poses - poses).max() < 1e-12
    assert targets.guess.shape == (5, kinematics.n_q)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("sample,shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint,gripper\n0,0,0,0,0,0,0,0\n",
         r"joints.csv:1: unexpected column 'gripper'; expected: x,y,z,rx,ry,rz \(tool poses, m/rad\) or shoulder_pan_joint,"
         r"shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint \(joint targets, rad\), and optionally sample"),
        ("x,y,z,shoulder_pan_joint,shoulder_lift_joint,elbow_joint\n0.5,0,0.3,0,-1,1\n",
         r"joints.csv:1: the header mixes task coordinates \(x,y,z\) and joint names \(shoulder_pan_joint,shoulder_lift_joint,elbow_joint\); "
         r"expected: x,y,z,rx,ry,rz \(tool poses, m/rad\) or shoulder_pan_joint,.*\(joint targets, rad\)"),
        ("shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint\n0,0,0,0,0\n",
         r"joints.csv:1: missing column 'wrist_3_joint'; expected: .*\(joint targets, rad\)"),
        ("# targets\nshoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint\n0,-1,1,0,1,0\n0,nan,1,0,1,0\n",
         r"joints.csv:4: column 'shoulder_lift_joint': 'nan' is not a finite number"),
        ("# units: elbow_joint=deg\nshoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint\n0,-1,1,0,1,0\n",
         r"joints.csv:1: column 'elbow_joint': unit 'deg' given, values must be SI \(rad\)"),
    ],
)
def test_bad_joint_trajectories(arm6r, tmp_path, content, message):
    machine, _ = arm6r
    path = tmp_path / "joints.csv"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(MeasurementFileError, match=message):
        read_trajectory(path, machine)


def test_joint_targets_outside_the_limits_are_a_warning(arm6r, tmp_path):
    """Recorded postures overshoot a URDF limit by a hair (the TIAGo data set's torso by 0.2 mm): said, not refused."""
    machine, _ = arm6r
    path = tmp_path / "joints.csv"
    path.write_text(",".join(ARM_JOINTS) + "\n0,-1,1,0,1,0\n0,-1,3.2,0,1,0\n", encoding="utf-8")
    trajectory = read_trajectory(path, machine)
    assert trajectory.warnings == (f"{path}: joint 'elbow_joint' is outside its URDF limits [-3.14159, 3.14159] on 1 row(s): line(s) 3",)


def test_cli_takes_the_fitting_flags_of_run(tmp_path, capsys, run_cli):
    """A fit tuned on the command line is the one compensated: --parameters none identifies no machine error, so A sends nominal commands."""
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n0.1,0.05,-1.0\n", encoding="utf-8")
    nominal = tmp_path / "none.csv"
    argv = ["compensate", str(PAPER), "--trajectory", str(trajectory), "--strategy", "A", "--loss", "huber", "--noise", "none"]
    assert run_cli([*argv, "--parameters", "none", "--out", str(nominal)]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0].startswith("strategy  A") and "  nc" not in printed  # no error source in the NC
    assert run_cli([*argv, "--out", str(tmp_path / "full.csv")]) == 0
    assert "left_ground_axial" in capsys.readouterr().out

    def rows(path):
        return np.array([[float(v) for v in line.split(",")] for line in path.read_text().splitlines() if line[:1].isdigit()])

    none, full = rows(nominal), rows(tmp_path / "full.csv")  # sample, x, y, z, left_q, right_q, back_q, d_x, d_y, d_z
    assert np.abs(full[:, 4:7] - none[:, 4:7]).max() == pytest.approx(4.83e-6, rel=0.01)  # the identified errors move the commands


def test_cli_timings_cover_every_phase(tmp_path, capsys, run_cli):
    """compensate's timings table showed 1.97 s of a 23 s command (the identification's phases only)."""
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n", encoding="utf-8")
    argv = ["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(tmp_path / "c.csv"), "--report", str(tmp_path / "r"), "--timings"]
    assert run_cli(argv) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    match = re.fullmatch(r"timings \(s\): load ([\d.]+), graph ([\d.]+), measurements ([\d.]+), eij ([\d.]+), solve ([\d.]+), "
                         r"compensation ([\d.]+), residual_error ([\d.]+), outputs ([\d.]+), report ([\d.]+), write ([\d.]+); total ([\d.]+)", last)
    assert match, last
    *phases, total = (float(v) for v in match.groups())
    assert sum(phases) <= total + 0.01  # parts of the total
    table = json.loads((tmp_path / "r" / "results.json").read_text())["timings"]
    assert list(table) == ["load", "graph", "measurements", "eij", "solve", "compensation", "residual_error", "outputs"]
    assert "drawing this report's figures and writing the files come after it" in (tmp_path / "r" / "report.html").read_text()
