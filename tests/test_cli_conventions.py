"""CLI conventions: a start that imports only the command that runs, ``--version``, ``python -m kincal``,
the exit statuses (0, 1 a failed check, 2 usage or input, 130 interrupt) and ``eij --q`` / ``eij --pose``."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import MACHINES, REPO

from kincal.commands import cli
from kincal.model.spatial import rotation_error

ARM = MACHINES / "arm6r" / "arm6r.urdf"
HEAVY = ("casadi", "matplotlib", "scipy.stats", "yourdfpy", "pinocchio")


def python(*code: str) -> subprocess.CompletedProcess:
    """``python ARGS...`` in a fresh process from the repository (so that this tree's kincal is imported)."""
    return subprocess.run([sys.executable, *code], capture_output=True, text=True, cwd=REPO, check=False,
                          env={**__import__("os").environ, "PYTHONPATH": str(REPO)})


def run(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


# ----------------------------------------------------------------------------- start-up


def test_the_cli_and_its_top_level_parser_import_nothing_heavy():
    done = python("-c", "import sys, kincal, kincal.commands.cli as c; c.build_parser(); "
                        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == ""


def test_machines_imports_no_plotting_statistics_or_urdf_library():
    done = python("-c", "import sys, contextlib, io\nfrom kincal.commands.cli import main\n"
                        "with contextlib.redirect_stdout(io.StringIO()): status = main(['machines'])\n"
                        f"print(status, ','.join(m for m in {HEAVY[1:]!r} if m in sys.modules))")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["0"]


def test_every_command_is_listed_with_the_help_its_module_gives(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        parser = cli.build_parser(name)
        action = next(a for a in parser._subparsers._group_actions if a.dest == "command")  # noqa: SLF001 - argparse keeps them there
        shown = {choice.dest: choice.help for choice in action._choices_actions}  # noqa: SLF001
        assert shown[name] == cli.COMMANDS[name], name
        assert f"    {name} " in out


def test_every_command_has_a_description_and_whole_sentences_of_help():
    """No command without a description; no option help cut mid-sentence (``--jit``'s ended in "... poses are")."""
    import argparse

    cut = []
    for name in cli.COMMANDS:
        parser = cli.build_parser(name)
        action = next(a for a in parser._subparsers._group_actions if a.dest == "command")  # noqa: SLF001
        sub = action.choices[name]
        assert sub.description and sub.description.endswith((".", ")")) and len(sub.description) > len(cli.COMMANDS[name]), name
        for option in sub._actions:  # noqa: SLF001
            text = option.help or ""
            if text and text != argparse.SUPPRESS and text.rstrip(")").split()[-1] in {"are", "is", "the", "a", "of", "by", "and", "or", "to"}:
                cut.append(f"{name} {'/'.join(option.option_strings) or option.dest}: {text}")
    assert not cut, "help cut mid-sentence:\n" + "\n".join(cut)


@pytest.mark.parametrize(("command", "wanted", "unwanted"), [
    ("identify", "write results.json and report.html into this folder (an empty one, or kincal's)", "simulated"),
    ("run", "and for a simulated experiment its readings as measurements/<instrument>_<setup>.csv", None),
])
def test_out_help_says_what_each_command_writes(capsys, command, wanted, unwanted):
    parser = cli.build_parser(command)
    sub = next(a for a in parser._subparsers._group_actions if a.dest == "command").choices[command]  # noqa: SLF001
    text = next(a.help for a in sub._actions if "--out" in a.option_strings)  # noqa: SLF001
    assert wanted in text and (unwanted is None or unwanted not in text), text


def test_seed_says_what_it_seeds():
    helps = {}
    for command in ("run", "calibrate", "montecarlo", "compensate", "predict"):
        parser = cli.build_parser(command)
        sub = next(a for a in parser._subparsers._group_actions if a.dest == "command").choices[command]  # noqa: SLF001
        helps[command] = next(a.help for a in sub._actions if "--seed" in a.option_strings)  # noqa: SLF001
    assert helps["run"] == helps["compensate"] == helps["predict"] == "simulated experiments: override the seed of the simulated noise (simulation.seed)"
    assert helps["calibrate"].startswith("an alias of --fold-seed: the shuffle of the cross-validation folds")
    assert helps["montecarlo"].startswith("root seed of the simulated noise and set-up errors of every run")


def test_a_command_help_shows_its_full_options(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["calibrate", "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "--tip TIP" in out and "--strict" in out and "--noise NOISE" in out


def test_public_names_resolve_lazily():
    done = python("-c", "import sys, kincal; before = 'casadi' in sys.modules; from kincal import Kinematics, KincalError, identify; "
                        "print(before, 'casadi' in sys.modules, sorted(kincal.__all__) == sorted(set(kincal.__all__)), "
                        "set(kincal.__all__) <= set(dir(kincal)))")
    assert done.stdout.split() == ["False", "True", "True", "True"], done.stderr
    import kincal

    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        kincal.nonsense  # noqa: B018


# ----------------------------------------------------------------------------- --version, python -m kincal


def test_version_is_the_package_metadata():
    done = python("-m", "kincal", "--version")
    assert (done.returncode, done.stdout) == (0, f"kincal {importlib.metadata.version('kincal')}\n"), done.stderr


def test_python_m_kincal_runs_the_cli():
    done = python("-m", "kincal", "machines")
    assert done.returncode == 0, done.stderr
    listed = {line.split()[0] for line in done.stdout.splitlines()}
    assert {"arm6r", "tsai_pkm"} <= listed


# ----------------------------------------------------------------------------- exit statuses


def tracker_csv(path, arm6r, noise: float, swap: bool = False):
    """40 postures of the nominal arm6r, the flange origin read with ``noise`` (m) per coordinate; x and y swapped if asked."""
    machine, kinematics = arm6r
    limits = np.array([machine.joint(n).limits for n in machine.actuated])
    q = limits[:, 0] + (limits[:, 1] - limits[:, 0]) * np.random.default_rng(3).random((40, 6))
    target = kinematics.tool_pose(q)[:, :3, 3] + noise * np.random.default_rng(4).standard_normal((40, 3))
    if swap:
        target = target[:, [1, 0, 2]]
    rows = [",".join([*machine.actuated, "x", "y", "z"])] + [",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(q, target)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_exit_1_when_a_strict_data_check_fails(arm6r, tmp_path, capsys):
    noisy = tracker_csv(tmp_path / "noisy.csv", arm6r, noise=0.5e-3)  # 50 times the noise stated below
    status, out, err = run(capsys, "calibrate", ARM, noisy, "--tip", "tool0", "--noise", "10um", "--strict", "--out", tmp_path / "out")
    assert status == cli.EXIT_FAILED_CHECK == 1
    assert err.startswith("kincal: error: --strict: the data do not fit the model") and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out").exists()
    status, _, _ = run(capsys, "calibrate", ARM, noisy, "--tip", "tool0", "--noise", "10um")
    assert status == 0  # without --strict the same problem is a warning


def test_exit_1_when_the_fit_of_wrong_data_fails(arm6r, tmp_path, capsys):
    swapped = tracker_csv(tmp_path / "swapped.csv", arm6r, noise=1e-5, swap=True)
    status, _, err = run(capsys, "calibrate", ARM, swapped, "--tip", "tool0", "--noise", "10um", "--strict", "--out", tmp_path / "out")
    assert status == 1 and "mirrored" in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("argv, pattern", [
    (["eij", "arm6r", "--pose", "0.1"], r"^kincal: error: --pose needs 6 values"),  # an input error
    (["show", "no_such_machine"], r"^kincal: error: .*no_such_machine"),
])
def test_exit_2_for_an_input_error(capsys, argv, pattern):
    status, out, err = run(capsys, *argv)
    assert (status, out) == (2, "")
    assert len(err.splitlines()) == 1 and __import__("re").search(pattern, err), err


def test_exit_2_for_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["eij", "arm6r"])  # neither --pose nor --q
    assert stop.value.code == 2
    assert "one of the arguments --pose --q is required" in capsys.readouterr().err


def test_exit_130_on_ctrl_c(capsys, monkeypatch):
    from kincal.commands import machines

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(machines, "run", interrupted)
    assert run(capsys, "machines") == (130, "", "kincal: interrupted; nothing written\n")


# ----------------------------------------------------------------------------- eij --q, eij --pose


def twist_difference(plus: np.ndarray, minus: np.ndarray, step: float) -> np.ndarray:
    """The central difference (6,) of two tool poses: translation, then rotation vector of R+ R-ᵀ (base frame), over 2 step."""
    rotation = rotation_error(np.eye(3)[None], (plus[:3, :3] @ minus[:3, :3].T)[None])[0]
    return np.r_[plus[:3, 3] - minus[:3, 3], rotation] / (2 * step)


def eij_json(capsys, *argv: str) -> dict:
    status, out, err = run(capsys, "eij", *argv, "--json")
    assert status == 0, err
    return json.loads(out)


def test_eij_q_of_the_serial_arm_is_the_central_difference_of_its_forward_model(arm6r, capsys):
    machine, kinematics = arm6r
    values = [0.3, -1.1, 1.4, -0.7, -1.2, 0.5]
    result = eij_json(capsys, "arm6r", "--q", *(f"{n}={v}" for n, v in zip(machine.actuated[:3], values[:3])),
                      "--q", *(f"{n}={v}" for n, v in zip(machine.actuated[3:], values[3:])))
    eij = np.array(result["eij"])
    assert [result["configuration"][n] for n in machine.actuated] == values
    q = np.array([values])
    step = 1e-6
    for j in range(eij.shape[1]):
        e = np.zeros(len(machine.parameters))
        e[j] = step
        expected = twist_difference(kinematics.tool_pose(q, e)[0], kinematics.tool_pose(q, -e)[0], step)
        np.testing.assert_allclose(eij[:, j], expected, atol=1e-8, err_msg=machine.parameters[j].name)
    assert np.abs(eij).max() > 0.5  # not trivially zero


def test_eij_q_of_the_tsai_pkm_is_the_central_difference_of_its_forward_solve(tsai, capsys):
    machine, kinematics = tsai
    actuated = {"left_q": 0.95, "right_q": 0.9, "back_q": 1.0}
    result = eij_json(capsys, "tsai_pkm", "--q", *(f"{n}={v}" for n, v in actuated.items()))
    eij = np.array(result["eij"])
    commands = np.array([[actuated[n] for n in machine.actuated]])
    step = 1e-6
    for j in range(eij.shape[1]):
        e = np.zeros(len(machine.parameters))
        e[j] = step
        plus = kinematics.tool_pose(kinematics.solve_forward(commands, e), e)[0]
        minus = kinematics.tool_pose(kinematics.solve_forward(commands, -e), -e)[0]
        np.testing.assert_allclose(eij[:, j], twist_difference(plus, minus, step), atol=1e-7, err_msg=machine.parameters[j].name)
    pose = kinematics.tool_pose(kinematics.solve_forward(commands))[0]
    np.testing.assert_allclose([result["pose"][c] for c in "xyz"], pose[:3, 3], atol=1e-12)


def test_eij_q_accepts_units_and_names_unknown_joints(capsys):
    status, out, err = run(capsys, "eij", "arm6r", "--q", "shoulder_pan_joint=1", "elbow=30deg")
    assert (status, out) == (2, "")
    assert err == ("kincal: error: --q: unknown actuated joint 'elbow' (did you mean 'elbow_joint'?); available: shoulder_pan_joint, shoulder_lift_joint, "
                   "elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint\n")
    status, _, err = run(capsys, "eij", "tsai_pkm", "--q", "left_q=0.9")
    assert status == 2 and "missing right_q, back_q" in err
    result = eij_json(capsys, "tsai_pkm", "--q", "left_q=950mm", "right_q=0.9", "back_q=1m")
    assert result["configuration"]["left_q"] == pytest.approx(0.95, abs=1e-15)


def test_eij_pose_of_the_serial_arm_reaches_8_random_reachable_poses(arm6r, capsys):
    machine, kinematics = arm6r
    limits = np.array([machine.joint(n).limits for n in machine.actuated])
    q = limits[:, 0] + (limits[:, 1] - limits[:, 0]) * np.random.default_rng(2024).random((8, 6))
    poses = kinematics.tool_pose(q)
    for pose, coordinates in zip(poses, kinematics.task_coordinates(poses)):
        result = eij_json(capsys, "arm6r", "--pose", *map(repr, coordinates.tolist()))
        solution = np.array([[result["configuration"][n] for n in machine.moving_joints]])
        np.testing.assert_allclose(kinematics.tool_pose(solution)[0], pose, atol=1e-9)
        np.testing.assert_allclose(result["eij"], kinematics.eij(solution)[0], atol=1e-12)
