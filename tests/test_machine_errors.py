"""Every bad machine description or pose gets a named KincalError with a one-line message.

Each bad file is the bundled Tsai PKM YAML, read with pyyaml, changed in one place and written to
``tmp_path`` (``urdf`` points at the bundled URDF by absolute path). The message must name the
file and the key path (or the sample and pose) and say what is accepted.
"""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest
import yaml
from conftest import MACHINES

from kincal import Kinematics, load_machine
from kincal.errors import (
    ConfigError,
    ConvergenceError,
    KincalError,
    MachineDefinitionError,
    OutsideWorkspaceError,
    SingularPoseError,
    UnitError,
    UnknownNameError,
)
from kincal.model.task_poses import poses_from_task

TSAI = MACHINES / "tsai_pkm"
TSAI_URDF = TSAI / "tsai_pkm.urdf"
HOME_STRUTS = [0.9178779875342911, 0.9178779875342911, 0.9]


@pytest.fixture(scope="module")
def source() -> dict:
    """The bundled Tsai PKM description as plain data, with the URDF by absolute path."""
    data = yaml.safe_load((TSAI / "tsai_pkm.yaml").read_text(encoding="utf-8"))
    data["urdf"] = str(TSAI_URDF)
    return data


@pytest.fixture
def write(tmp_path, source):
    """``write(change)``: the Tsai YAML with ``change(data)`` applied, written to a file in tmp_path."""

    def write(change=None, name: str = "machine.yaml"):
        data = copy.deepcopy(source)
        if change is not None:
            change(data)
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True), encoding="utf-8")
        return path

    return write


def raises(kind: type[KincalError], pattern: str, call, *args, **kwargs) -> KincalError:
    """Assert ``call`` raises exactly ``kind`` (not only a subclass of it) with a one-line message."""
    with pytest.raises(kind, match=pattern) as info:
        call(*args, **kwargs)
    assert type(info.value) is kind
    assert "\n" not in str(info.value)
    return info.value


def at(path, key: str) -> str:
    """The escaped ``file: key: `` prefix of a message about a YAML key."""
    return "^" + re.escape(f"{path}: {key}: ")


def _drop(key: str):
    return lambda data: data.pop(key)


# (id, change, error class, key path, message pattern after the key)
YAML_CASES = [
    ("unknown top-level key", lambda d: d.update(colour="red"), ConfigError, "colour",
     r"unknown key 'colour'; accepted: kincal_machine, name, urdf, .*error_sources, error_functions"),
    ("unknown key in an es", lambda d: d["error_sources"][0].update(colour="red"), ConfigError, "error_sources[0].colour",
     r"unknown key 'colour'; accepted: name, index, joint, component, tolerance"),
    ("unknown es joint", lambda d: d["error_sources"][0].update(joint="left_jX"), UnknownNameError, "error_sources[0].joint",
     r"unknown joint 'left_jX' \(did you mean 'left_j5', 'left_j4' or 'left_j2'\?\); available: left_j1, left_j2, left_q, left_j4, left_j5, right_j1, .*tool_mount$"),
    ("unknown tool frame", lambda d: d.update(tool="spindle"), UnknownNameError, "tool",
     r"unknown frame 'spindle'; available: back_end, .*base_link, .*platform, .*tool$"),
    ("unknown base frame", lambda d: d.update(base="floor"), UnknownNameError, "base",
     r"unknown frame 'floor'; available: back_end, .*base_link"),
    ("loop with a missing frame", lambda d: d["loops"][0].update(frames=["right_end", "nowhere"]), UnknownNameError,
     "loops[0].frames[1]", r"unknown frame 'nowhere'; available: "),
    ("unknown loop type", lambda d: d["loops"][1].update(type="spherical"), ConfigError, "loops[1].type",
     r"expected one of full, position, got 'spherical'$"),
    ("unknown actuated joint", lambda d: d.update(actuated=["left_q", "right_q", "back_qq"]), UnknownNameError, "actuated[2]",
     r"unknown actuated joint 'back_qq' \(did you mean 'back_q'\?\); available: left_j1, .*back_q, "),
    # without the back loop the back strut is on no path from the root to the tool: the loop is missing, the joint exists
    ("actuated joint of a dropped loop", lambda d: d["loops"].pop(), MachineDefinitionError, "actuated[2]",
     r"actuated joint 'back_q' is not connected to the tool: no loop closes its chain, which ends at link\(s\) back_end and is on no "
     r"path from the root to the base, tool or loop frames; add the loop that joins back_end to the frame it meets$"),
    ("task shorter than actuated", lambda d: d.update(task=["x", "y"]), MachineDefinitionError, "task",
     r"2 task coordinates but 3 actuated joints; the NC needs one command per coordinate"),
    ("unknown task coordinate", lambda d: d.update(task=["x", "y", "w"]), ConfigError, "task[2]",
     r"expected one of x, y, z, rx, ry, rz, i, j, k, got 'w'$"),
    ("ef on a missing joint",
     lambda d: d.update(error_functions=[{"name": "screw", "joint": "nope_q", "component": "offset", "basis": "polynomial",
                                          "degree": 1, "tolerance": "40 um"}]),
     UnknownNameError, "error_functions[0].joint", r"unknown joint 'nope_q'; available: left_j1, "),
    ("unknown ef basis",
     lambda d: d.update(error_functions=[{"name": "screw", "joint": "left_q", "component": "offset", "basis": "chebyshev",
                                          "degree": 1, "tolerance": "40 um"}]),
     UnknownNameError, "error_functions[0].basis", r"unknown error-function basis 'chebyshev'; available: fourier, polynomial$"),
    ("angle unit on a translation", lambda d: d["error_sources"][0].update(tolerance="0.02 deg"), UnitError,
     "error_sources[0].tolerance", r"'deg' is not a unit of length \('deg' is a unit of angle\); accepted: m, mm, um"),
    ("length unit on a rotation", lambda d: d["error_sources"][11].update(tolerance="20 um"), UnitError,
     "error_sources[11].tolerance", r"'um' is not a unit of angle \('um' is a unit of length\); accepted: rad, mrad"),
    ("bare 70 for 70 um", lambda d: d["error_sources"][0].update(tolerance=70), UnitError, "error_sources[0].tolerance",
     r"tolerance 70 m is implausibly large for a geometric error \(above 10 mm\); bare numbers are SI \(m\)"),
    ("unknown unit", lambda d: d["error_sources"][0].update(tolerance="1 furlong"), UnitError, "error_sources[0].tolerance",
     r"'furlong' is not a unit of length; accepted: m, mm, um"),
    ("negative tolerance", lambda d: d["error_sources"][0].update(tolerance="-5 um"), UnitError, "error_sources[0].tolerance",
     r"tolerance must be a positive length"),
    ("duplicate es name", lambda d: d["error_sources"][1].update(name="left_ground_y"), ConfigError, "error_sources",
     r"error source name 'left_ground_y' is used twice$"),
    ("duplicate es index", lambda d: d["error_sources"][1].update(index=1), ConfigError, "error_sources",
     r"error source index 1 is used twice \(at 'left_ground_z'\)$"),
    ("unknown es component", lambda d: d["error_sources"][0].update(component="tw"), ConfigError, "error_sources[0].component",
     r"expected one of tx, ty, tz, rx, ry, rz, offset, got 'tw'$"),
    ("es missing its tolerance", lambda d: d["error_sources"][0].pop("tolerance"), ConfigError, "error_sources[0].tolerance",
     r"missing required key 'tolerance'$"),
    ("unknown home joint", lambda d: d["home"].update(left_qq=0.9), ConfigError, "home.left_qq",
     r"unknown key 'left_qq'; accepted: left_j1, "),
    ("workspace of the wrong size", lambda d: d["workspace"].update(center=[0.0, -0.9]), ConfigError, "workspace.center",
     r"expected a list of 3 quantities \(length, length, length\), got \[0.0, -0.9\]$"),
    ("singularity threshold not a number", lambda d: d.update(singularity_condition="high"), ConfigError, "singularity_condition",
     r"expected a number > 1, got 'high'"),
]


@pytest.mark.parametrize(("change", "kind", "key", "message"), [case[1:] for case in YAML_CASES], ids=[case[0] for case in YAML_CASES])
def test_bad_yaml_names_the_file_and_the_key(write, change, kind, key, message):
    path = write(change)
    raises(kind, at(path, key) + message, load_machine, path)


def test_missing_required_key(write):
    path = write(_drop("tool"))
    raises(ConfigError, "^" + re.escape(f"{path}: tool: missing required key 'tool'") + "$", load_machine, path)


def test_unsupported_schema_version(write):
    path = write(lambda d: d.update(kincal_machine=2))
    raises(ConfigError, at(path, "kincal_machine") + r"unsupported schema version 2; accepted: 1$", load_machine, path)


def test_yaml_syntax_error_names_the_line(tmp_path, source):
    lines = yaml.safe_dump(source, sort_keys=False).splitlines()
    line = lines.index("tool: tool")
    lines[line] = "tool: tool: spindle"
    path = tmp_path / "broken.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    raises(ConfigError, "^" + re.escape(f"{path}:{line + 1}: invalid YAML: mapping values are not allowed here") + "$", load_machine, path)


def test_missing_yaml_file(tmp_path):
    path = tmp_path / "nothing.yaml"
    raises(ConfigError, "^" + re.escape(f"{path}: file not found") + "$", load_machine, path)


# ---------------------------------------------------------------------------- URDF


def test_missing_urdf_file(write, tmp_path):
    missing = tmp_path / "elsewhere.urdf"
    path = write(lambda d: d.update(urdf=str(missing)))
    raises(MachineDefinitionError, "^" + re.escape(f"{missing}: URDF file not found") + "$", load_machine, path)


def test_urdf_that_is_not_xml(write, tmp_path, capfd):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text("<robot name='x'>\n  <link name='a'>\n</robot>\n")
    path = write(lambda d: d.update(urdf=str(urdf)))
    raises(MachineDefinitionError, "^" + re.escape(f"{urdf}:3: not a readable URDF: not XML (mismatched tag: line 3"), load_machine, path)
    raises(MachineDefinitionError, "^" + re.escape(f"{urdf}:3: not a readable URDF: not XML"), load_machine, urdf)  # a bare URDF too
    assert capfd.readouterr().err == ""  # nothing logged behind the user's back (yourdfpy logs XML errors)


def test_xml_that_is_not_a_robot(write, tmp_path, capfd):
    urdf = tmp_path / "page.urdf"
    urdf.write_text("<?xml version='1.0'?>\n<html><body/></html>\n")
    path = write(lambda d: d.update(urdf=str(urdf)))
    raises(MachineDefinitionError, "^" + re.escape(f"{urdf}: not a URDF: the root element is <html>, expected <robot>") + "$", load_machine, path)
    assert capfd.readouterr().err == ""


def test_urdf_element_without_a_name(tmp_path):
    urdf = tmp_path / "anonymous.urdf"
    urdf.write_text("<robot name='r'><link/></robot>\n")
    raises(MachineDefinitionError, "^" + re.escape(f"{urdf}: a <link> has no name") + "$", load_machine, urdf)


def test_unknown_tool_of_a_bare_urdf():
    urdf = MACHINES / "arm6r" / "arm6r.urdf"
    raises(UnknownNameError, "^" + re.escape(f"{urdf}: unknown frame 'flange'; available: base_link, ") + ".*tool0", load_machine, urdf, tool="flange")


# ---------------------------------------------------------------------------- mobility


def test_mobility_too_high_when_a_loop_is_cut_to_position_only(write):
    path = write(lambda d: d["loops"][0].update(type="position"))
    machine = load_machine(path)
    raises(MachineDefinitionError, "^" + re.escape(f"{path}: mobility is 6 (15 moving joints, closure rank 9) but 3 joints are actuated: "
           "loop 'right' is position-only (3 equations), which leaves the machine free to turn there; with 'type: full' "
           "(frames right_end, platform_right coincide) the mobility is 3") + "$", Kinematics, machine)


def test_mobility_does_not_match_two_actuated_joints(write):
    def two_actuators(data):
        data.update(actuated=["left_q", "right_q"], task=["x", "y"])
        data.pop("workspace")

    path = write(two_actuators)
    machine = load_machine(path)
    raises(MachineDefinitionError, "^" + re.escape(f"{path}: mobility is 3 (15 moving joints, closure rank 12) but 2 joints are actuated"),
           Kinematics, machine)


# ---------------------------------------------------------------------------- the `constrained` shorthand


def test_constrained_shorthand_generates_the_papers_count(write):
    tolerance = {"translation": "20 um", "rotation": "0.02 deg", "offset": "40 um"}
    shorthand = [
        {"joint": "left_j2", "constrained": True, "tolerance": tolerance},  # passive revolute about y: 5
        {"joint": "left_q", "constrained": True, "tolerance": tolerance, "prefix": "left_strut"},  # actuated prismatic along z: 5 + offset
        {"joint": "left_platform", "constrained": True, "tolerance": tolerance, "prefix": "b_left"},  # fixed: 6
    ]
    machine = load_machine(write(lambda d: d.update(error_sources=shorthand)))
    assert machine.parameter_names == (
        "left_j2_tx", "left_j2_ty", "left_j2_tz", "left_j2_rx", "left_j2_rz",
        "left_strut_tx", "left_strut_ty", "left_strut_rx", "left_strut_ry", "left_strut_rz", "left_strut_offset",
        "b_left_tx", "b_left_ty", "b_left_tz", "b_left_rx", "b_left_ry", "b_left_rz",
    )
    assert [p.index for p in machine.parameters] == list(range(1, 18))
    by_name = {p.name: p for p in machine.parameters}
    assert by_name["left_j2_tx"].tolerance == pytest.approx(20e-6)
    assert by_name["left_j2_rz"].tolerance == pytest.approx(np.radians(0.02))
    assert by_name["left_strut_offset"].kind == "length" and by_name["left_strut_offset"].tolerance == pytest.approx(40e-6)
    assert [(t.joint, t.component) for t in machine.error_terms][5:11] == [
        ("left_q", c) for c in ("tx", "ty", "rx", "ry", "rz", "offset")
    ]


def test_constrained_shorthand_needs_a_frame_axis(write, tmp_path):
    text = TSAI_URDF.read_text(encoding="utf-8")
    start = text.index('<joint name="left_j2"')
    axis = text.index('<axis xyz="0 1 0"/>', start)
    tilted = tmp_path / "tilted.urdf"
    tilted.write_text(text[:axis] + '<axis xyz="0 0.6 0.8"/>' + text[axis + len('<axis xyz="0 1 0"/>'):], encoding="utf-8")
    shorthand = [{"joint": "left_j2", "constrained": True, "tolerance": {"translation": "20 um", "rotation": "0.02 deg"}}]
    path = write(lambda d: d.update(urdf=str(tilted), error_sources=shorthand))
    raises(MachineDefinitionError, at(path, "error_sources[0].joint")
           + r"joint 'left_j2' has axis \[0.0, 0.6, 0.8\], not a frame axis; list its error sources explicitly$", load_machine, path)


def test_constrained_shorthand_needs_every_tolerance_group(write):
    shorthand = [{"joint": "left_q", "constrained": True, "tolerance": {"translation": "20 um", "rotation": "0.02 deg"}}]
    path = write(lambda d: d.update(error_sources=shorthand))
    raises(ConfigError, at(path, "error_sources[0].tolerance") + r"missing tolerance for the offset components$", load_machine, path)


def test_constrained_shorthand_unit_mistake_names_the_group(write):
    shorthand = [{"joint": "left_j2", "constrained": True, "tolerance": {"translation": "20 um", "rotation": "20 um"}}]
    path = write(lambda d: d.update(error_sources=shorthand))
    raises(UnitError, at(path, "error_sources[0].tolerance.rotation") + r"'um' is not a unit of angle", load_machine, path)


# ---------------------------------------------------------------------------- poses


def test_pose_outside_the_workspace_names_the_sample(tsai):
    machine, kinematics = tsai
    targets = poses_from_task(machine.task, [[0.0, 0.0, -0.9], [0.5, 0.0, -0.9]])
    error = raises(OutsideWorkspaceError, r"^sample 1: target \(0.5, 0, -0.9\) \(x, y, z\) is outside the workspace "
                   r"\(0, 0, -0.9\) ± \(0.19, 0.19, 0.38\)$", kinematics.solve_inverse, targets)
    assert error.sample == 1
    np.testing.assert_allclose(error.pose, [0.5, 0.0, -0.9])


def test_forward_kinematics_that_cannot_close(tsai):
    _, kinematics = tsai
    struts = np.array([HOME_STRUTS, [0.1, 0.1, 0.1]])  # 0.1 m struts cannot reach the platform
    error = raises(ConvergenceError, r"^sample 1: forward kinematics did not converge at \(0.1, 0.1, 0.1\)$", kinematics.solve_forward, struts)
    assert error.sample == 1


def test_inverse_kinematics_of_an_unreachable_pose(arm6r):
    machine, kinematics = arm6r
    target = poses_from_task(machine.task, [[3.0, 0.0, 0.5, 0.0, 0.0, 0.0]])  # 3 m away; the arm reaches 0.85 m
    raises(ConvergenceError, r"^sample 0: inverse kinematics did not converge \(unreachable pose\?\) at \(3, 0, 0.5, 0, 0, 0\)$",
           kinematics.solve_inverse, target)


def test_near_singular_pose_by_the_machines_threshold(write):
    path = write(lambda d: d.update(singularity_condition=2.0))  # every pose of the Tsai PKM is "singular" at cond > 2
    kinematics = Kinematics(load_machine(path))
    target = poses_from_task(kinematics.machine.task, [[0.0, 0.0, -0.9]])
    error = raises(SingularPoseError, r"^sample 0: near-singular pose at \(0, 0, -0.9\): inverse kinematics Jacobian has condition number "
                   r"[0-9.]+ \(threshold 2\)$", kinematics.solve_inverse, target)
    assert error.sample == 0
    raises(SingularPoseError, r"^sample 0: near-singular pose at \(0.917878, 0.917878, 0.9\): forward kinematics Jacobian",
           kinematics.solve_forward, np.array([HOME_STRUTS]))


def test_serial_arm_at_its_wrist_singularity(arm6r):
    machine, kinematics = arm6r
    q = np.array([[0.3, -1.2, 1.5, -0.8, 0.0, 0.4]])  # wrist_2 = 0: the wrist_1 and wrist_3 axes are parallel
    error = raises(SingularPoseError, r"^sample 0: near-singular pose at \(.*\): inverse kinematics Jacobian has condition number "
                   r"\S+ \(threshold 1e\+08\)$", kinematics.solve_inverse, kinematics.tool_pose(q), guess=q)
    assert error.sample == 0
    q[0, 4] = 0.7  # away from it the same pose solves
    np.testing.assert_allclose(kinematics.solve_inverse(kinematics.tool_pose(q), guess=q + 0.05), q, atol=1e-10)
