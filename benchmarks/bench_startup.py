"""Whole-process start-up: each ``kincal`` command against a bare interpreter in the same run.

    python benchmarks/bench_startup.py [--runs N]

Times, as separate processes (``subprocess``, wall clock, after one warm-up run each), the
commands below and ``python -c pass`` interleaved run by run, and prints the median of N runs
of each, its difference to the bare interpreter's median and the ratio. Cases:

- ``kincal --help`` and ``kincal machines`` (no fit: start-up only);
- ``kincal calibrate`` of the bundled arm6r (UR5 geometry) from 60 simulated laser-tracker
  postures (0.1-1 mm / mrad of error on every joint origin, 15 µm noise), report included
  (``--out``: calibrated URDF, experiment.yaml, results.json, report.html with its figures);
- ``kincal run`` of the paper's experiment (``machines/tsai_pkm/paper_experiment.yaml``).

Targets (issue 15): --help and machines within 0.3 s of the bare interpreter, calibrate and run
within 1.0 s. The results are in benchmarks/README.md ("Start-up").
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kincal.model.kinematics import Kinematics  # noqa: E402
from kincal.serial.calibration import load_serial  # noqa: E402

ARM = REPO / "machines" / "arm6r" / "arm6r.urdf"
PAPER = REPO / "machines" / "tsai_pkm" / "paper_experiment.yaml"
NOISE = 15e-6
POSTURES = 60
INSTRUMENT = np.eye(4)  # 2.7 m away, turned by 2 rad, as in bench_serial.py
INSTRUMENT[:3, :3] = __import__("scipy.spatial.transform", fromlist=["Rotation"]).Rotation.from_euler("XYZ", [0.3, -0.2, 2.0]).as_matrix()
INSTRUMENT[:3, 3] = [2.5, -1.0, 0.4]
TARGET = np.array([0.02, -0.03, 0.12, 1.0])


def postures_csv(path: Path) -> Path:
    """60 postures of arm6r with geometric errors, seen by a tracker with 15 µm noise (kincal's joint + x,y,z CSV)."""
    machine = load_serial(ARM, "tool0")
    kinematics = Kinematics(machine)
    rng = np.random.default_rng(1)
    errors = np.zeros(len(machine.parameters))
    for term in machine.error_terms:
        if machine.joint(term.joint).type != "fixed":
            errors[term.parameter] = rng.uniform(0.1, 1.0) * rng.choice([-1.0, 1.0]) * 1e-3
    limits = np.array([machine.joint(n).limits or (-np.pi, np.pi) for n in machine.actuated])
    q = limits[:, 0] + (limits[:, 1] - limits[:, 0]) * np.random.default_rng(31).random((POSTURES, len(limits)))
    seen = (INSTRUMENT @ kinematics.tool_pose(q, errors) @ TARGET)[:, :3] + NOISE * np.random.default_rng(1031).standard_normal((POSTURES, 3))
    rows = [",".join([*machine.actuated, "x", "y", "z"])] + [",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(q, seen)]
    path.write_text("# simulated: m, rad\n" + "\n".join(rows) + "\n")
    return path


def wall(command: list[str]) -> float:
    """One run's wall time in seconds; a failed run stops the benchmark with its output."""
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} exited {done.returncode}:\n{done.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="counted runs per command (default 5)")
    runs = parser.parse_args().runs
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        csv = postures_csv(folder / "arm6r_60.csv")
        kincal = [sys.executable, "-m", "kincal"]
        cases = {
            "kincal --help": [*kincal, "--help"],
            "kincal machines": [*kincal, "machines"],
            f"kincal calibrate arm6r ({POSTURES} postures, --out)": [*kincal, "calibrate", str(ARM), str(csv), "--tip", "tool0",
                                                                   "--noise", f"{NOISE}m", "--out", str(folder / "calibrated")],
            "kincal run paper_experiment.yaml": [*kincal, "run", str(PAPER)],
        }
        bare = [sys.executable, "-c", "pass"]
        rows = []
        for label, command in cases.items():
            wall(command)  # warm-up: the file cache, CasADi's and the kernel's
            if "calibrate" in label:
                wall(command)  # the second run overwrites its own outputs, as every counted run does
            times, bare_times = [], []
            for _ in range(runs):
                bare_times.append(wall(bare))
                times.append(wall(command))
            median, base = statistics.median(times), statistics.median(bare_times)
            rows.append((label, base, median, min(times), max(times)))
    print(f"{'command':<48} {'bare python':>11} {'median':>8} {'min':>7} {'max':>7} {'- bare':>8} {'/ bare':>7}   (s, {runs} runs)")
    for label, base, median, low, high in rows:
        print(f"{label:<48} {base:11.3f} {median:8.3f} {low:7.3f} {high:7.3f} {median - base:8.3f} {median / base:7.1f}")


if __name__ == "__main__":
    main()
