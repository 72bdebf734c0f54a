"""Whole-process start-up: each ``kincal`` command against a bare interpreter in the same run.

    python benchmarks/bench_startup.py [--runs N]

Times, as separate processes (``subprocess``, after one warm-up run each), the commands below
and ``python -c pass`` interleaved run by run, and prints the median of N runs of each: wall
time and CPU time (user + system, the kernel's accounting of the finished child; steadier than
wall time on a shared machine), and each one's difference to the bare interpreter's. Cases:

- ``kincal --help`` and ``kincal machines`` (no fit: start-up only);
- ``kincal calibrate`` of the bundled arm6r (UR5 geometry) from 60 simulated laser-tracker
  postures (0.1-1 mm / mrad of error on every joint origin, 15 µm noise), report included
  (``--out``: calibrated URDF, experiment.yaml, results.json, report.html with its figures);
- ``kincal run`` of the paper's experiment (``machines/tsai_pkm/paper_experiment.yaml``);
- what the calibrate case is made of: the same command without ``--out`` (the fit, no report),
  a process that only imports matplotlib (``Figure`` and the Agg canvas, no pyplot), and one
  that imports it and draws the report's five figures from the calibrate case's results.json:
  the report's floor on this machine, whatever kincal does around it.

Targets (issue 15): --help and machines within 0.3 s of the bare interpreter, calibrate and run
within 1.0 s. The results are in benchmarks/README.md ("Start-up").
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kincal.model.kinematics import Kinematics  # noqa: E402
from kincal.serial.calibration import load_serial  # noqa: E402

sys.path.insert(0, str(REPO / "benchmarks"))
from simulated_arm import ARM, NOISE, TIP, random_configurations, realistic_errors, tracker_positions, write_postures  # noqa: E402

PAPER = REPO / "machines" / "tsai_pkm" / "paper_experiment.yaml"
POSTURES = 60

FIGURES = """
import json
from kincal.report import figures
document = json.load(open({results!r}))
for draw in (figures.residual_figure_png, figures.residual_histogram_png, figures.component_figure_png, figures.identified_png,
             figures.singular_values_png):
    assert draw(document)
"""
"""The floor of the report: matplotlib's import and the calibrate report's five figures of the calibrate case's results.json."""


def postures_csv(path: Path) -> Path:
    """60 postures of the simulated arm (``benchmarks/simulated_arm.py``) seen by the tracker with 15 µm noise (kincal's joint + x,y,z CSV)."""
    machine = load_serial(ARM, TIP)
    q = random_configurations(machine, POSTURES, 31)
    return write_postures(path, machine.actuated, q, tracker_positions(Kinematics(machine), q, realistic_errors(machine), noise_seed=1031))


def timed(command: list[str]) -> tuple[float, float]:
    """One run's wall time and CPU time (user + system, from the kernel's accounting of the child) in seconds.

    The command runs in the repository with it first on ``PYTHONPATH``: this tree's kincal is timed.

    A failed run stops the benchmark with its output.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} exited {done.returncode}:\n{done.stderr}")
    return elapsed, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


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
            f"kincal calibrate arm6r ({POSTURES} postures, --out)": [*kincal, "calibrate", str(ARM), str(csv), "--tip", TIP,
                                                                   "--noise", f"{NOISE}m", "--out", str(folder / "calibrated")],
            "kincal run paper_experiment.yaml": [*kincal, "run", str(PAPER)],
            "  calibrate without --out (no report)": [*kincal, "calibrate", str(ARM), str(csv), "--tip", TIP, "--noise", f"{NOISE}m"],
            "  floor: import matplotlib (Figure, Agg)": [sys.executable, "-c", "import matplotlib.figure, matplotlib.backends.backend_agg"],
            "  floor: that + the report's five figures": [sys.executable, "-c", FIGURES.format(results=str(folder / "calibrated" / "results.json"))],
        }
        bare = [sys.executable, "-c", "pass"]
        rows = []
        for label, command in cases.items():
            timed(command)  # warm-up: the file cache, CasADi's and the kernel's
            if "--out" in label:
                timed(command)  # the second run overwrites its own outputs, as every counted run does
            pairs = [(timed(bare), timed(command)) for _ in range(runs)]  # interleaved: bare, command, bare, ...
            walls, cpus = [p[1][0] for p in pairs], [p[1][1] for p in pairs]
            base_wall, base_cpu = statistics.median(p[0][0] for p in pairs), statistics.median(p[0][1] for p in pairs)
            rows.append((label, base_wall, statistics.median(walls), min(walls), max(walls), base_cpu, statistics.median(cpus)))
    print(f"whole process, seconds, median of {runs} runs; 'bare': python -c pass in the same run")
    print(f"{'command':<48} {'bare wall':>9} {'wall':>7} {'min':>7} {'max':>7} {'wall-bare':>9} {'bare cpu':>8} {'cpu':>7} {'cpu-bare':>8}")
    for label, base, median, low, high, base_cpu, cpu in rows:
        print(f"{label:<48} {base:9.3f} {median:7.3f} {low:7.3f} {high:7.3f} {median - base:9.3f} {base_cpu:8.3f} {cpu:7.3f} {cpu - base_cpu:8.3f}")


if __name__ == "__main__":
    main()
