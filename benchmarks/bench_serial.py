"""Serial calibration: kincal against the peers that install with pip (FIGAROH, pybotics).

    python benchmarks/bench_serial.py [--figaroh-python PY] [--pybotics-python PY] [--quick]

Two cases, each run by every tool on the same data, timed in the same run:

1. **Simulated 6R arm** (``machines/arm6r``, UR5 geometry): 0.1-1 mm / 0.1-1 mrad on every
   component of every joint origin and offset, a laser tracker 2.7 m away turned by 2 rad,
   a target 0.13 m off the flange, 15 µm noise per coordinate; 60 training and 60 held-out
   postures. Held-out RMS distance against the measured points (noise floor ``sqrt(3) σ``)
   and against the noise-free truth.
2. **TIAGo, real motion-capture data** (``../shared/datasets/tiago-mocap``, 37 postures):
   registration only, joint offsets and full geometry; training RMS and leave-one-out
   cross-validated RMS (the same folds for every tool).

The peers run in their own virtual environments (pybotics pins numpy < 2, so it cannot share
one with FIGAROH): create them with

    python -m venv /tmp/peer && /tmp/peer/bin/pip install figaroh
    python -m venv /tmp/peer_pyb && /tmp/peer_pyb/bin/pip install pybotics

A peer whose interpreter is missing is reported as not run. Results: benchmarks/serial_peer.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kincal.identification.options import FitOptions  # noqa: E402
from kincal.identification.postures import read_postures  # noqa: E402
from kincal.identification.validation import fold_indices  # noqa: E402
from kincal.model.kinematics import Kinematics  # noqa: E402
from kincal.serial.calibration import SerialOptions, calibrate, load_serial  # noqa: E402

sys.path.insert(0, str(REPO / "benchmarks"))
from simulated_arm import ARM, NOISE, random_configurations, realistic_errors, tracker_positions, write_postures  # noqa: E402

TIAGO = REPO.parent / "shared" / "datasets" / "tiago-mocap"
UR5_MDH = [  # pybotics rows (alpha, a, theta, d): the arm6r URDF written as modified DH
    [0.0, 0.0, np.pi, 0.089159],
    [np.pi / 2, 0.0, 0.0, 0.0],
    [0.0, -0.425, 0.0, 0.0],
    [0.0, -0.39225, 0.0, 0.10915],
    [np.pi / 2, 0.0, 0.0, 0.09465],
    [-np.pi / 2, 0.0, 0.0, 0.0823],
]

FIGAROH_CONFIG = """\
_metadata:
  schema_version: "2.0"
  config_type: "robot_configuration"
robot:
  name: "{name}"
  properties:
    joints:
      active_joints: {joints}
tasks:
  calibration:
    enabled: true
    parameters:
      calibration_level: "full_params"
      include_non_geometric: false
      outlier_threshold: 0.05
    kinematics:
      base_frame: "universe"
      tool_frame: "{tip}"
    measurements:
      markers:
        - name: "marker"
          reference_joint: "{last}"
          measurable_dof: [true, true, true, false, false, false]
      poses:
        base_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        tool_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    data:
      source_file: "{data}"
      validation_data_file: ""
      number_of_samples: {count}
"""

FIGAROH_SCRIPT = textwrap.dedent('''\
    """Run FIGAROH on one training file: fit (timed), predict held-out postures, optional k-fold CV."""
    import contextlib, io, json, logging, sys, time, warnings
    warnings.filterwarnings("ignore")
    logging.disable(logging.CRITICAL)
    import numpy as np, pandas as pd, pinocchio as pin
    from figaroh.calibration.base_calibration import BaseCalibration
    from figaroh.calibration.calibration_tools import calc_updated_fkm, drop_calibration_parameters
    from figaroh.tools.robot import load_robot

    class Calibration(BaseCalibration):
        def cost_function(self, var):  # the documented minimal subclass
            return self.PEE_measured - calc_updated_fkm(self.model, self.data, var, self.q_measured, self.calib_config)

    job = json.loads(sys.argv[1])
    robot = load_robot(job["urdf"], load_by_urdf=True)
    train = pd.read_csv(job["train"])
    MODELS = {"none": ("joint_offset", True), "offsets": ("joint_offset", False), "full": ("full_params", False)}

    def fit(label, dels=()):
        level, frames_only = MODELS[label]
        c = Calibration(robot, job["config"], del_list=list(dels))
        c.calib_config.update(calib_model=level, known_baseframe=False, known_tipframe=False)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            c.initialize()
            if frames_only:
                drop_calibration_parameters(c.calib_config, [n for n in c.calib_config["param_name"] if not (n.startswith("base_") or "EE" in n)])
            c.solve(plotting=False, enable_logging=False, html_report=False)
        return c

    def predict(c, frame, rows=None):
        rows = np.arange(len(frame)) if rows is None else rows
        q = np.tile(pin.neutral(c.model), (len(rows), 1))
        for i in c.calib_config["actJoint_idx"]:
            q[:, c.model.joints[i].idx_q] = frame[c.model.names[i]].to_numpy()[rows]
        return calc_updated_fkm(c.model, c.data, c.LM_result.x, q, dict(c.calib_config, NbSample=len(rows))).reshape(3, -1).T

    out = {}
    measured = train[["x1", "y1", "z1"]].to_numpy()
    for label in job["models"]:
        start = time.perf_counter()
        c = fit(label)
        entry = {"fit_time": time.perf_counter() - start, "parameters": len(c.LM_result.x),
                 "train": predict(c, train).tolist()}
        if job.get("held"):
            entry["held"] = predict(c, pd.read_csv(job["held"])).tolist()
        if job.get("folds"):
            distances = np.zeros(len(train))
            start = time.perf_counter()
            for held in job["folds"]:
                distances[held] = np.linalg.norm(predict(fit(label, held), train, np.array(held)) - measured[held], axis=1)
            entry["cv_rms"] = float(np.sqrt(np.mean(distances ** 2)))
            entry["cv_time"] = time.perf_counter() - start
        out[label] = entry
    print(json.dumps(out))
''')

PYBOTICS_SCRIPT = textwrap.dedent('''\
    """Run pybotics' documented calibration (OptimizationHandler + scipy least_squares) on the simulated arm."""
    import json, sys, time, warnings
    warnings.filterwarnings("ignore")
    import numpy as np
    from scipy.optimize import least_squares
    from pybotics.kinematic_chain import MDHKinematicChain
    from pybotics.optimization import OptimizationHandler, optimize_accuracy
    from pybotics.robot import Robot
    from pybotics.tool import Tool

    job = json.loads(sys.argv[1])
    data = np.load(job["data"])
    start = time.perf_counter()
    robot = Robot(MDHKinematicChain(np.array(job["mdh"])), tool=Tool())
    # pybotics has no registration: the instrument frame is started from a Kabsch fit of the
    # nominal flange points (what a pybotics user has to do by hand), the target from zero
    flange = np.array([robot.fk(q)[:3, 3] for q in data["q_train"]])
    a, b = flange - flange.mean(0), data["p_train"] - data["p_train"].mean(0)
    u, _, vt = np.linalg.svd(a.T @ b)
    r = vt.T @ np.diag([1, 1, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
    world = np.eye(4); world[:3, :3] = r; world[:3, 3] = data["p_train"].mean(0) - r @ flange.mean(0)
    robot.world_frame = world
    handler = OptimizationHandler(robot=robot, kinematic_chain_mask=True, tool_mask=[True, True, True, False, False, False], world_mask=True)
    result = least_squares(optimize_accuracy, handler.generate_optimization_vector(), args=(handler, data["q_train"], data["p_train"]), method="lm")
    handler.apply_optimization_vector(result.x)
    elapsed = time.perf_counter() - start
    held = np.array([handler.robot.fk(q)[:3, 3] for q in data["q_held"]])
    print(json.dumps({"fit_time": elapsed, "parameters": int(result.x.size), "held": held.tolist(), "nfev": int(result.nfev)}))
''')


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=1))))


def run_peer(python: str | None, script: str, job: dict, folder: Path) -> dict | str:
    """Run a peer script with its own interpreter; its JSON output, or why it did not run."""
    if not python or not Path(python).exists():
        return f"not run: no interpreter at {python}"
    path = folder / "peer.py"
    path.write_text(script)
    done = subprocess.run([python, str(path), json.dumps(job)], capture_output=True, text=True, timeout=3600)
    if done.returncode != 0:
        return "failed: " + (done.stderr.strip().splitlines() or ["(no output)"])[-1]
    return json.loads(done.stdout.strip().splitlines()[-1])


def write_figaroh_csv(path: Path, names, q: np.ndarray, positions: np.ndarray) -> None:
    lines = [",".join([*names, "x1", "y1", "z1"])]
    lines += [",".join(repr(float(v)) for v in (*row, *p)) for row, p in zip(q, positions)]
    path.write_text("\n".join(lines) + "\n")


def simulated_case(args: argparse.Namespace, folder: Path) -> list[list[str]]:
    machine = load_serial(ARM, "tool0")
    kinematics = Kinematics(machine)
    errors = realistic_errors(machine)
    q_train, q_held = random_configurations(machine, 60, 31), random_configurations(machine, 60, 32)
    p_train = tracker_positions(kinematics, q_train, errors, noise_seed=1031)
    p_held = tracker_positions(kinematics, q_held, errors, noise_seed=1032)
    truth = tracker_positions(kinematics, q_held, errors)
    train_csv = write_postures(folder / "train.csv", machine.actuated, q_train, p_train)
    held_csv = write_postures(folder / "held.csv", machine.actuated, q_held, p_held)
    options = SerialOptions(noise=NOISE)
    start = time.perf_counter()
    calibrate(ARM, train_csv, "tool0", options, kinematics=kinematics)  # cold: builds the CasADi functions (once per machine and batch size)
    cold = time.perf_counter() - start
    start = time.perf_counter()
    calibration = calibrate(ARM, train_csv, "tool0", options, validate=held_csv, kinematics=kinematics)
    kincal_time = time.perf_counter() - start
    result = calibration.identification
    predicted = p_held - result.validation.residual_after.reshape(-1, 3)
    floor = NOISE * np.sqrt(3.0)
    rows = [["kincal", f"{kincal_time:.3f} (first call {cold:.2f})", "1.0", str(len(result.pruning.kept)),
             f"{rms(predicted, p_held) * 1e6:.1f}", f"{rms(predicted, p_held) / floor:.3f}", f"{rms(predicted, truth) * 1e6:.1f}"]]
    baseline = kincal_time
    before = result.validation.before["rms"]

    figaroh_csv = folder / "arm_train_figaroh.csv"
    held_figaroh = folder / "arm_held_figaroh.csv"
    write_figaroh_csv(figaroh_csv, machine.moving_joints, q_train, p_train)
    write_figaroh_csv(held_figaroh, machine.moving_joints, q_held, p_held)
    config = folder / "arm6r_figaroh.yaml"
    config.write_text(FIGAROH_CONFIG.format(name="arm6r", joints=json.dumps(list(machine.moving_joints)), tip="tool0",
                                            last=machine.moving_joints[-1], data=figaroh_csv, count=len(q_train)))
    figaroh = run_peer(args.figaroh_python, FIGAROH_SCRIPT, {"urdf": str(ARM), "config": str(config), "train": str(figaroh_csv),
                                                              "held": str(held_figaroh), "models": ["full"]}, folder)
    if isinstance(figaroh, dict):
        f = figaroh["full"]
        rows.append(["FIGAROH 1.0.2 (full_params)", f"{f['fit_time']:.3f}", f"{f['fit_time'] / baseline:.1f}", str(f["parameters"]),
                     f"{rms(f['held'], p_held) * 1e6:.1f}", f"{rms(f['held'], p_held) / floor:.3f}", f"{rms(f['held'], truth) * 1e6:.1f}"])
    else:
        rows.append(["FIGAROH 1.0.2", figaroh, "", "", "", "", ""])
    npz = folder / "arm.npz"
    np.savez(npz, q_train=q_train, p_train=p_train, q_held=q_held)
    pybotics = run_peer(args.pybotics_python, PYBOTICS_SCRIPT, {"data": str(npz), "mdh": UR5_MDH}, folder)
    if isinstance(pybotics, dict):
        rows.append([f"pybotics 3.1.2 (MDH, {pybotics['nfev']} evaluations)", f"{pybotics['fit_time']:.3f}", f"{pybotics['fit_time'] / baseline:.1f}",
                     str(pybotics["parameters"]), f"{rms(pybotics['held'], p_held) * 1e6:.1f}", f"{rms(pybotics['held'], p_held) / floor:.3f}",
                     f"{rms(pybotics['held'], truth) * 1e6:.1f}"])
    else:
        rows.append(["pybotics 3.1.2", pybotics, "", "", "", "", ""])
    print(f"\n## Simulated 6R arm: 60 training + 60 held-out postures, tracker noise {NOISE * 1e6:.0f} µm, "
          f"noise floor sqrt(3)σ = {floor * 1e6:.1f} µm, held-out before calibration {before * 1e6:.0f} µm\n")
    print_table(["tool", "fit time (s)", "time / kincal", "parameters", "held-out RMS (µm)", "/ noise floor", "vs truth (µm)"], rows)
    return rows


def tiago_case(args: argparse.Namespace, folder: Path) -> None:
    machine = load_serial(TIAGO / "tiago.urdf", "wrist_ft_tool_link")
    kinematics = Kinematics(machine)
    data = read_postures(machine, TIAGO / "train.csv")
    count = data.measurements.count
    folds = count if not args.quick else 5
    parts = fold_indices(count, folds, 0)
    kincal: dict[str, dict] = {}

    def run(fit: FitOptions, cross_validate: int | None = None):
        return calibrate(TIAGO / "tiago.urdf", TIAGO / "train.csv", "wrist_ft_tool_link",
                         SerialOptions(fit=fit, cross_validate=cross_validate), kinematics=kinematics).identification

    serial = SerialOptions().fit
    run(serial)  # cold
    for subset in ("none", "offsets", "full"):
        fit = replace(serial, parameters=subset)
        start = time.perf_counter()
        result = run(fit)
        fit_time = time.perf_counter() - start
        start = time.perf_counter()
        cv = run(fit, folds).cross_validation.results[subset]
        kincal[subset] = {"train": result.training.after["rms"], "cv": cv["rms"], "parameters": len(result.pruning.kept),
                          "fit_time": fit_time, "cv_time": time.perf_counter() - start - fit_time}
    start = time.perf_counter()
    selected = run(replace(serial, select="cv"))
    fit_time = time.perf_counter() - start
    start = time.perf_counter()
    cv = run(replace(serial, select="cv"), folds).cross_validation.results["full"]
    kincal["select"] = {"train": selected.training.after["rms"], "cv": cv["rms"], "parameters": len(selected.pruning.kept),
                        "fit_time": fit_time, "cv_time": time.perf_counter() - start - fit_time, "tolerances": sorted(set(cv["tolerances"]))}
    csv = folder / "tiago_train_figaroh.csv"
    write_figaroh_csv(csv, data.measurements.joint_names, data.measurements.joints, data.positions)
    config = folder / "tiago_figaroh.yaml"
    config.write_text(FIGAROH_CONFIG.format(name="tiago", joints=json.dumps(list(data.measurements.joint_names)), tip="wrist_ft_tool_link",
                                            last="arm_7_joint", data=csv, count=count))
    figaroh = run_peer(args.figaroh_python, FIGAROH_SCRIPT, {"urdf": str(TIAGO / "tiago.urdf"), "config": str(config), "train": str(csv),
                                                              "models": ["none", "offsets", "full"], "folds": [p.tolist() for p in parts]}, folder)
    published = {"none": ("3.37", "4.87"), "offsets": ("2.88", "4.23"), "full": ("1.7", "3.2-3.7")}
    labels = {"none": "registration only", "offsets": "joint offsets", "full": "full geometry"}
    rows = []
    for subset in ("none", "offsets", "full"):
        k = kincal[subset]
        row = [labels[subset], str(k["parameters"]), f"{k['train'] * 1e3:.3f}", f"{k['cv'] * 1e3:.3f}", f"{k['fit_time']:.2f} / {k['cv_time']:.1f}"]
        if isinstance(figaroh, dict):
            f = figaroh[subset]
            train = rms(f["train"], data.positions)
            row += [str(f["parameters"]), f"{train * 1e3:.3f}", f"{f['cv_rms'] * 1e3:.3f}", f"{f['fit_time']:.2f} / {f['cv_time']:.1f}"]
        else:
            row += [figaroh, "", "", ""]
        row += list(published[subset])
        rows.append(row)
    k = kincal["select"]
    rows.append([f"full geometry, --select cv (tolerance chosen inside each fold: {', '.join(f'{t:g}' for t in k['tolerances'])})",
                 str(k["parameters"]), f"{k['train'] * 1e3:.3f}", f"{k['cv'] * 1e3:.3f}", f"{k['fit_time']:.2f} / {k['cv_time']:.1f}",
                 "", "", "", "", "", ""])
    name = "leave-one-out" if folds == count else f"{folds}-fold"
    print(f"\n## TIAGo real data (37 postures): training RMS and {name} cross-validated RMS (mm), same folds for both tools\n")
    print_table(["model", "kincal params", "kincal train", f"kincal {name}", "kincal time fit / CV (s)",
                 "FIGAROH params", "FIGAROH train", f"FIGAROH {name}", "FIGAROH time fit / CV (s)",
                 "published train", "published held-out (62 other postures)"], rows)


def print_table(header: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figaroh-python", default="/tmp/peer/bin/python", help="interpreter of a venv with figaroh")
    parser.add_argument("--pybotics-python", default="/tmp/peer_pyb/bin/python", help="interpreter of a venv with pybotics")
    parser.add_argument("--quick", action="store_true", help="5-fold instead of leave-one-out on TIAGo")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        simulated_case(args, Path(folder))
        tiago_case(args, Path(folder))


if __name__ == "__main__":
    main()
