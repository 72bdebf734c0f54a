"""The bundled Stewart-Gough hexapod: its geometry against the closed-form inverse kinematics, its
error model against the strut-length equation, its experiments' identifiability (as README.md says),
units of its error-function coefficients, and the loop and mobility errors of a broken copy.

Independent truth: the inverse kinematics of a 6-UPS platform is closed form,
``q_i = |p + R b_i - A_i|`` (A_i base joints, b_i platform joints, p, R the platform pose), from the
dimensions written in the YAML header, not from the URDF.
"""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import MACHINES
from scipy.spatial.transform import Rotation

from kincal import Kinematics, load_machine
from kincal.commands.cli import main
from kincal.errors import MachineDefinitionError, UnitError
from kincal.identification.experiment import experiment_from_document
from kincal.identification.pipeline import identify
from kincal.model.parameters import Parameter
from kincal.model.task_poses import poses_from_task
from kincal.report.results import format_table, results_document, results_text
from kincal.report.units import parameter_display

FOLDER = MACHINES / "hexapod_6ups"
BASE_AZIMUTHS = np.radians([-10, 10, 110, 130, 230, 250])
PLATFORM_AZIMUTHS = np.radians([-50, 50, 70, 170, 190, 290])
A = 0.5 * np.stack([np.cos(BASE_AZIMUTHS), np.sin(BASE_AZIMUTHS), np.zeros(6)], axis=1)
B = 0.3 * np.stack([np.cos(PLATFORM_AZIMUTHS), np.sin(PLATFORM_AZIMUTHS), np.zeros(6)], axis=1)
TOOL = np.array([0.0, 0.0, 0.1])  # in the platform frame
TRACKER_TRUTH = {"leg2_base_y": 25e-6, "leg4_platform_x": 15e-6, "leg6_platform_z": -12e-6, "leg3_length": 40e-6,
                 "leg1_lead_c1": 3e-5, "leg5_lead_c1": -2e-5}


@pytest.fixture(scope="module")
def hexapod():
    machine = load_machine(FOLDER / "hexapod_6ups.yaml")
    return machine, Kinematics(machine)


def strut_lengths(poses: np.ndarray) -> np.ndarray:
    """Closed-form inverse kinematics: ``|p + R b_i - A_i|`` for tool poses (N, 4, 4) -> (N, 6)."""
    rotation = poses[:, :3, :3]
    platform = poses[:, :3, 3] - rotation @ TOOL
    return np.linalg.norm(platform[:, None, :] + np.einsum("nij,kj->nki", rotation, B) - A[None], axis=2)


def workspace_poses(machine, count: int, seed: int) -> np.ndarray:
    ws = machine.workspace
    return poses_from_task(machine.task, ws.center + (np.random.default_rng(seed).random((count, 6)) - 0.5) * ws.size)


def test_inverse_kinematics_is_the_closed_form_strut_length(hexapod):
    machine, kinematics = hexapod
    poses = workspace_poses(machine, 40, 1)
    q = kinematics.solve_inverse(poses)
    np.testing.assert_allclose(q[:, kinematics.actuated_index], strut_lengths(poses), atol=1e-12)
    np.testing.assert_allclose(kinematics.tool_pose(q), poses, atol=1e-12)
    home = kinematics.solve_inverse(poses_from_task(machine.task, [machine.workspace.center]))
    np.testing.assert_allclose(home[0], machine.home_configuration(), atol=1e-12)  # every passive joint 0 at home


def test_a_strut_offset_and_a_lead_error_change_that_strut_length_only(hexapod):
    """The real machine driven by commands q closes with |B_i - A_i| = q_i + offset_i + c1_i (q_i - x0)."""
    machine, kinematics = hexapod
    names = list(machine.parameter_names)
    e = np.zeros(len(names))
    offset, lead, x0 = 40e-6, 3e-5, 0.7747171529431284
    e[names.index("leg3_length")] = offset
    e[names.index("leg3_lead_c1")] = lead
    commands = kinematics.solve_inverse(workspace_poses(machine, 12, 2))[:, kinematics.actuated_index]
    real = kinematics.tool_pose(kinematics.solve_forward(commands, e), e)
    expected = commands.copy()
    expected[:, 2] += offset + lead * (commands[:, 2] - x0)
    np.testing.assert_allclose(strut_lengths(real), expected, atol=1e-12)


def test_rx_ry_rz_are_the_rotation_vector_in_the_base_frame(hexapod):
    machine, kinematics = hexapod
    rotation = Rotation.from_euler("xyz", [3.0, -2.0, 4.0], degrees=True)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation.as_matrix(), [0.01, -0.02, 0.81]
    task = kinematics.task_coordinates(pose[None])[0]
    np.testing.assert_allclose(task, [0.01, -0.02, 0.81, *rotation.as_rotvec()], atol=1e-15)
    np.testing.assert_allclose(poses_from_task(machine.task, [task])[0], pose, atol=1e-15)
    # the rotational workspace is ±5 deg about each axis, written "10 deg" in the YAML
    np.testing.assert_allclose(machine.workspace.size[3:], np.radians([10.0, 10.0, 10.0]), rtol=1e-15)


def test_lead_error_coefficients_are_in_metres_per_metre(hexapod, capsys, example_result):
    machine, _ = hexapod
    lead = machine.parameters[machine.parameter_index("leg1_lead_c1")]
    assert (lead.unit, lead.kind, lead.power) == ("m/m", "length", 1)
    assert lead.tolerance == pytest.approx(10e-6 / 0.175, rel=1e-12)  # 10 µm over half the stroke 0.6 .. 0.95 m
    assert machine.parameters[machine.parameter_index("leg1_length")].unit == "m"
    assert main(["show", "hexapod_6ups"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"leg1_lead_c1 +leg1_q\.offset +57\.14 µm/m ", out)
    assert re.search(r"leg1_length +leg1_q\.offset +50 µm ", out)
    # a 6-D workspace is sampled, and `kincal show` says so
    assert "over 264 poses of the workspace, sampled: its 64 corners and 200 random poses (a grid of 5 per coordinate would be 15625 poses)" in out
    result = example_result(FOLDER / "ballbar_experiment.yaml")
    assert re.search(r"45  leg3_lead_c1 +µm/m +30 ", format_table(result))
    entries = {e["name"]: e for e in json.loads(results_text(results_document(result, "run")))["error_sources"]}
    assert entries["leg3_lead_c1"]["unit"] == "m/m" and entries["leg3_lead_c1"]["identified"] == pytest.approx(3e-5, rel=1e-6)
    assert entries["leg4_base_x"]["unit"] == "m"


@pytest.mark.parametrize(("kind", "variable_kind", "power", "unit", "scale", "label"), [
    ("length", "", 0, "m", 1e6, "µm"),
    ("length", "length", 1, "m/m", 1e6, "µm/m"),
    ("length", "length", 2, "m/m^2", 1e6, "µm/m²"),
    ("length", "length", 3, "m/m^3", 1e6, "µm/m³"),
    ("angle", "length", 1, "rad/m", 1e6, "µrad/m"),
    ("angle", "length", 2, "rad/m^2", 1e6, "µrad/m²"),
    ("length", "angle", 1, "m/rad", 1e6 * math.pi / 180, "µm/deg"),
    ("angle", "angle", 1, "rad/rad", 1e6 * math.pi / 180, "µrad/deg"),
])
def test_an_error_function_coefficient_is_per_unit_of_its_variable(kind, variable_kind, power, unit, scale, label):
    """c_k of (x - x0)^k: unit(deviation) / unit(x)^k in SI (results.json), and read per metre or per degree."""
    coefficient = Parameter("c", 1, kind, 1e-5, variable_kind=variable_kind, power=power)
    assert coefficient.unit == unit
    shown_scale, shown_label = parameter_display(coefficient)
    assert shown_label == label and shown_scale == pytest.approx(scale, rel=1e-15)


def names_of(result, indices) -> set[str]:
    return {result.experiment.parameters[j].name for j in indices}


def test_tracker_identifies_33_classical_parameters_and_the_leads(example_result):
    """README: rank 48 of 57 columns; the tracker's registration takes the 6 along-strut base joint
    locations, the target plate's location one platform joint per axis; every injected error is recovered."""
    result = example_result(FOLDER / "tracker_experiment.yaml")
    names = [p.name for p in result.experiment.parameters]
    tolerances = np.array([p.tolerance for p in result.experiment.parameters])
    singular = np.linalg.svd(result.matrix / result.sigma[:, None] * tolerances, compute_uv=False)
    assert int(np.sum(singular > 1e-9 * singular[0])) == 48 and len(names) == 57
    merged = names_of(result, [s.parameter for s in result.pruning.steps])
    assert {f"leg{i}_base_z" for i in range(1, 7)} <= merged and len(merged) == 9
    assert sum(name.startswith("leg") and "_platform_" in name for name in merged) == 3
    assert all(step.status == "correlated" for step in result.pruning.steps)
    assert machine_combinations(result) == 39  # 42 - 9 classical, and the 6 leads
    values = result.values()
    for name, true in TRACKER_TRUTH.items():
        assert values[names.index(name)] == pytest.approx(true, rel=1e-6), name
    others = [abs(values[j]) / tolerances[j] for j in result.pruning.kept if names[j] not in TRACKER_TRUTH]
    assert max(others) < 1e-6
    assert result.warnings == []
    # each target its own registration and reflector error: the platform's rotation is lost too, 42 - 12 + 6 machine combinations
    document = yaml.safe_load((FOLDER / "tracker_experiment.yaml").read_text(encoding="utf-8"))
    document["instruments"][0]["errors"] = "per_setup"
    document.pop("preferred")
    document["fit"] = {"parameters": "full"}  # only M matters here: no cross-validated choice of the model
    separate = identify(experiment_from_document(document, FOLDER / "tracker_experiment.yaml"))
    assert machine_combinations(separate) == 36


def machine_combinations(result) -> int:
    """rank(W M diag(tol)) minus the rank of its instrument columns: the machine combinations the readings see."""
    tolerances = np.array([p.tolerance for p in result.experiment.parameters])
    scaled = result.matrix / result.sigma[:, None] * tolerances
    n_machine = len(result.experiment.machine.parameters)
    ranks = [np.sum(s > 1e-9 * s[0]) for s in (np.linalg.svd(m, compute_uv=False) for m in (scaled, scaled[:, n_machine:]))]
    return int(ranks[0] - ranks[1])


def test_ballbar_identifies_14_machine_combinations_and_warns_about_the_rest(example_result):
    """README: the ball bar sees 19 machine combinations (rank 31 of 69, 12 of them its own ES) and
    keeps 14; measuring the tracker experiment's errors, it warns that the pruned ones bias the others."""
    path = FOLDER / "ballbar_experiment.yaml"
    result = example_result(path)
    tolerances = np.array([p.tolerance for p in result.experiment.parameters])
    singular = np.linalg.svd(result.matrix / result.sigma[:, None] * tolerances, compute_uv=False)
    assert int(np.sum(singular > 1e-9 * singular[0])) == 31 and len(tolerances) == 69
    assert machine_combinations(result) == 19
    kept_machine = names_of(result, [j for j in result.pruning.kept if j < 48])
    assert kept_machine == {"leg1_base_x", "leg1_base_y", "leg3_base_x", "leg3_base_y", "leg4_base_x", "leg4_base_y", "leg5_base_x",
                            "leg6_base_x", *(f"leg{i}_lead_c1" for i in range(1, 7))}
    names = [p.name for p in result.experiment.parameters]
    values = result.values()
    for name, true in {"leg4_base_x": 25e-6, "leg1_base_y": 15e-6, "leg3_lead_c1": 3e-5, "leg5_lead_c1": -2e-5}.items():
        assert values[names.index(name)] == pytest.approx(true, rel=1e-6), name
    assert result.warnings == []

    document = yaml.safe_load(path.read_text(encoding="utf-8"))
    document["simulation"]["true_errors"] = dict(TRACKER_TRUTH)
    biased = identify(experiment_from_document(document, path))
    warned = {re.match(r"the simulated true error (\w+) = ", w).group(1) for w in biased.warnings if w.startswith("the simulated true error")}
    assert warned == {"leg2_base_y", "leg4_platform_x", "leg6_platform_z", "leg3_length"}
    (length,) = [w for w in biased.warnings if "leg3_length" in w]
    assert re.fullmatch(
        r"the simulated true error leg3_length = 4e-05 m was pruned as correlated: it changes the readings by up to 78\.\d times their "
        r"noise \(RMS 42\.\d\); the kept error sources absorb it, so their identified values are biased: bby_table_ball_x by -3\.54e-05 m, .*",
        length,
    )
    lead = biased.values()[names.index("leg1_lead_c1")]
    assert abs(lead - 3e-5) > 5e-6  # the bias is real: the lead error comes out wrong by more than 5 µm/m


# ---------------------------------------------------------------------------- broken copies: loops and mobility


@pytest.fixture
def broken(tmp_path):
    """``broken(change, urdf_change=None)``: the hexapod YAML (and URDF) changed, written to tmp_path."""
    source = yaml.safe_load((FOLDER / "hexapod_6ups.yaml").read_text(encoding="utf-8"))

    def write(change, urdf_change=None) -> Path:
        data = copy.deepcopy(source)
        change(data)
        urdf = FOLDER / "hexapod_6ups.urdf"
        if urdf_change is not None:
            changed = tmp_path / "hexapod_6ups.urdf"
            changed.write_text(urdf_change(urdf.read_text(encoding="utf-8")), encoding="utf-8")
            urdf = changed
        data["urdf"] = str(urdf)
        path = tmp_path / "machine.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True), encoding="utf-8")
        return path

    return write


def one_line_error(kind, pattern, call, *args):
    with pytest.raises(kind, match=pattern) as info:
        call(*args)
    assert type(info.value) is kind and "\n" not in str(info.value)


def test_a_spherical_cut_given_as_full_names_the_loop(broken):
    path = broken(lambda d: d["loops"][0].update(type="full"))
    one_line_error(
        MachineDefinitionError,
        "^" + re.escape(f"{path}: mobility is 3 (21 moving joints, closure rank 18) but 6 joints are actuated: loop 'leg2' is full "
                        "(6 equations) and its 3 orientation equations over-constrain the machine (its frames leg2_end, platform_leg2 differ by ")
        + r"117 deg at home\); a spherical joint cut there is a position-only loop: with 'type: position' the mobility is 6$",
        Kinematics, load_machine(path),
    )


def test_a_repeated_loop_over_constrains_the_machine(broken):
    path = broken(lambda d: d["loops"].append({"name": "leg2_again", "frames": ["leg2_end", "platform_leg2"], "type": "position"}))
    one_line_error(
        MachineDefinitionError,
        "^" + re.escape(f"{path}: the loops over-constrain the machine: closure rank 15 of 18 equations; the equations of loop(s) "
                        "'leg2', 'leg2_again' repeat constraints the others already impose, so the loops cannot close once the machine has "
                        "errors; remove the redundant loop (or cut a full loop that over-constrains to position-only)") + "$",
        Kinematics, load_machine(path),
    )


def test_too_few_actuated_joints_for_the_mobility(broken):
    def five(data):
        data.update(actuated=data["actuated"][:5], task=["x", "y", "z", "rx", "ry"])
        data.pop("workspace")

    path = broken(five)
    one_line_error(
        MachineDefinitionError,
        "^" + re.escape(f"{path}: mobility is 6 (21 moving joints, closure rank 15) but 5 joints are actuated; check the loops and the "
                        "actuated list: actuate 1 more joint(s) or close another loop") + "$",
        Kinematics, load_machine(path),
    )


def test_a_leg_with_parallel_universal_joint_axes_is_singular_everywhere(broken):
    def parallel_axes(urdf: str) -> str:
        start = urdf.index('<joint name="leg3_u2"')
        end = urdf.index("</joint>", start)
        return urdf[:start] + urdf[start:end].replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>') + urdf[end:]

    path = broken(lambda d: None, parallel_axes)
    one_line_error(
        MachineDefinitionError,
        "^" + re.escape(f"{path}: the passive joints leg3_u1, leg3_u2 can move together without changing any loop closure at home and at "
                        "every one of 5 random configurations near it: singular everywhere; the forward kinematics cannot fix them (dh/du "
                        "has rank 14 for 15 passive joints); check their axes (two parallel axes through one point?)") + "$",
        Kinematics, load_machine(path),
    )


def test_a_missing_loop_leaves_the_actuated_joint_disconnected(broken):
    path = broken(lambda d: d["loops"].pop())  # the leg6 loop
    one_line_error(
        MachineDefinitionError,
        "^" + re.escape(f"{path}: actuated[5]: actuated joint 'leg6_q' is not connected to the tool: no loop closes its chain, which ends "
                        "at link(s) leg6_end and is on no path from the root to the base, tool or loop frames; add the loop that joins "
                        "leg6_end to the frame it meets") + "$",
        load_machine, path,
    )


def test_a_rotational_workspace_takes_angles(broken):
    path = broken(lambda d: d["workspace"].update(size=[0.12, 0.12, 0.12, "10 um", "10 deg", "10 deg"]))
    one_line_error(UnitError, "^" + re.escape(f"{path}: workspace.size[3]: 'um' is not a unit of angle ('um' is a unit of length); accepted: rad"),
                   load_machine, path)
    path = broken(lambda d: d["workspace"].update(size=[0.12, 0.12, 0.12, math.radians(10), "10 deg", "0.1745 rad"]))
    np.testing.assert_allclose(load_machine(path).workspace.size[3:], [math.radians(10)] * 2 + [0.1745], rtol=1e-12)


def test_the_machine_format_example_is_the_bundled_hexapod():
    """docs/machine-format.md's second worked example quotes hexapod_6ups.yaml: every value it shows is the file's."""
    text = (MACHINES.parent / "docs" / "machine-format.md").read_text(encoding="utf-8")
    (block,) = [b for b in re.findall(r"```yaml\n(.*?)```", text, flags=re.S) if "name: hexapod_6ups" in b]
    quoted = yaml.safe_load(block)
    bundled = yaml.safe_load((FOLDER / "hexapod_6ups.yaml").read_text(encoding="utf-8"))
    for key in ("kincal_machine", "name", "urdf", "base", "tool", "actuated", "task", "loops"):
        assert quoted[key] == bundled[key], key
    assert quoted["workspace"] == bundled["workspace"] and quoted["home"]["leg1_q"] == bundled["home"]["leg1_q"]
    for section in ("error_sources", "error_functions"):
        entries = {entry["name"]: entry for entry in bundled[section]}
        for entry in quoted[section]:
            assert {k: v for k, v in entries[entry["name"]].items() if k != "meaning"} == entry, entry["name"]
