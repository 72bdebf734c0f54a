"""The bundled 3-axis machine tool: its 21 ISO 230-1 error motions, their identification, and their physics."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MACHINES

from kincal import Kinematics, load_machine
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import identify

FOLDER = MACHINES / "machine_tool_3axis"
EXPERIMENT = FOLDER / "interferometer_experiment.yaml"
INJECTED = {"exx_c1": 2.0e-5, "exy_c2": 3.0e-5, "ebz_c1": 5.0e-5, "ec0y": 40e-6}
# the 18 error functions: (ISO name, joint.component, polynomial degree)
FUNCTIONS = {
    "exx": ("x_axis.offset", 3), "eyx": ("y_axis.ty", 2), "ezx": ("y_axis.tz", 2),
    "eax": ("y_axis.rx", 2), "ebx": ("y_axis.ry", 2), "ecx": ("y_axis.rz", 2),
    "eyy": ("y_axis.offset", 3), "exy": ("z_axis.tx", 2), "ezy": ("z_axis.tz", 2),
    "eay": ("z_axis.rx", 2), "eby": ("z_axis.ry", 2), "ecy": ("z_axis.rz", 2),
    "ezz": ("z_axis.offset", 3), "exz": ("z_carriage.tx", 2), "eyz": ("z_carriage.ty", 2),
    "eaz": ("z_carriage.rx", 2), "ebz": ("z_carriage.ry", 2), "ecz": ("z_carriage.rz", 2),
}
SQUARENESS = {"ec0y": "y_axis.rz", "eb0z": "z_axis.ry", "ea0z": "z_axis.rx"}


@pytest.fixture(scope="module")
def machine_tool():
    machine = load_machine(FOLDER / "machine_tool_3axis.yaml")
    return machine, Kinematics(machine)


@pytest.fixture(scope="module")
def result(machine_tool):
    return identify(load_experiment(EXPERIMENT), kinematics=machine_tool[1])


def test_the_21_error_motions_expand_to_their_coefficients(machine_tool):
    machine, _ = machine_tool
    assert tuple(machine.actuated) == ("x_axis", "y_axis", "z_axis") and tuple(machine.task) == ("x", "y", "z")
    expected = dict(SQUARENESS)
    for name, (where, degree) in FUNCTIONS.items():
        expected.update({f"{name}_c{k}": where for k in range(1, degree + 1)})  # constant: false
    assert len(expected) == 3 + 3 * 3 + 15 * 2 == 42
    names = [p.name for p in machine.parameters]
    assert sorted(names) == sorted(expected)
    terms = {machine.parameters[t.parameter].name: f"{t.joint}.{t.component}" for t in machine.error_terms}
    assert terms == expected


def test_show_lists_the_coefficients(capsys):
    from kincal.commands.cli import main

    assert main(["show", "machine_tool_3axis"]) == 0
    out = capsys.readouterr().out
    assert "error sources (42)" in out
    for name in ("ec0y", "exx_c3", "eyx_c2", "ecz_c2"):
        assert name in out


def test_experiment_recovers_the_injected_error_motions(result):
    names = [p.name for p in result.experiment.parameters]
    kept = {names[j] for j in result.pruning.kept}
    assert set(INJECTED) <= kept
    identified = result.values()
    for name, true in INJECTED.items():
        assert identified[names.index(name)] == pytest.approx(true, rel=1e-6), name
    others = [abs(identified[j]) / result.experiment.parameters[j].tolerance for j in result.pruning.kept if names[j] not in INJECTED]
    assert max(others) < 1e-6


def test_a_pure_x_lead_error_moves_the_tool_by_c1_x_along_x(machine_tool):
    machine, kinematics = machine_tool
    names = [p.name for p in machine.parameters]
    lead = 2.0e-5
    e = np.zeros(len(names))
    e[names.index("exx_c1")] = lead
    rng = np.random.default_rng(4)
    commands = rng.uniform([0.0, 0.0, 0.0], [1.0, 0.8, 0.5], size=(25, 3))
    nominal = kinematics.tool_pose(kinematics.solve_forward(commands))
    real = kinematics.tool_pose(kinematics.solve_forward(commands, e), e)
    np.testing.assert_allclose(nominal[:, :3, 3], commands, atol=1e-12)  # tool point = (X, Y, Z)
    shift = real[:, :3, 3] - nominal[:, :3, 3]
    np.testing.assert_allclose(shift[:, 0], lead * commands[:, 0], rtol=1e-7, atol=1e-14)
    np.testing.assert_allclose(shift[:, 1:], 0.0, atol=1e-14)
    np.testing.assert_allclose(real[:, :3, :3], nominal[:, :3, :3], atol=1e-14)
