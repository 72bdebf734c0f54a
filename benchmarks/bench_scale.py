"""Identification time and peak memory against the number of readings, 10^2 to 10^5.

    python benchmarks/bench_scale.py [--case ident calibrate] [--sizes 100 1000 10000 100000]
                                     [--baseline /tmp/scale-base] [--data DIR]

Each measurement is a fresh process (``PYTHONPATH`` pointed at the code measured), so that its
peak resident memory (``ru_maxrss`` of that child, from ``os.wait4``) is its own:

a. ``ident``: :func:`kincal.identification.pipeline.identify` of the paper's experiment
   (``machines/tsai_pkm/paper_experiment.yaml``: Tsai PKM, three ball-bar circles, grid EIJ,
   pruning, linear least squares then the nonlinear refinement) with the circles' samples
   raised to give N readings (``benchmarks/bench_run.py``'s scaling, whose 10^5 case took the
   47.6 s of issue 15). The time is that of ``identify`` alone (the kinematics built inside it,
   the files already read); the memory the whole process's.
b. ``calibrate``: ``kincal calibrate machines/arm6r/arm6r.urdf CSV --tip tool0 --noise 0.015mm``
   as a whole process (interpreter, imports, reading the CSV, the fit, no ``--out``) on a CSV of
   N simulated postures (``benchmarks/simulated_arm.py``, as ``tests/test_serial_calibration.py``: random postures within
   the joint limits, 0.1-1 mm / 0.1-1 mrad on every joint origin component and offset, a tracker
   2.7 m away turned by 2 rad, a target 0.13 m off the flange, 15 µm noise per coordinate).
   N postures are 3 N readings: within today's ceiling of 500,000 readings, past the 100,000 of
   a baseline tree from 62e5b37, so the child lifts the default of
   :class:`~kincal.identification.limits.Limits` (that tree's calibrate has no ``--max-readings``).

``--baseline DIR`` measures a second code tree (e.g. ``git worktree add /tmp/scale-base 62e5b37``)
on the same data, in a column beside. The CSVs are kept in ``--data`` (default a folder in the
system's temporary folder) and reused. It asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PAPER = REPO / "machines" / "tsai_pkm" / "paper_experiment.yaml"

IDENT_CHILD = """
import dataclasses, json, sys, time
from kincal.identification.experiment import load_experiment
from kincal.identification.limits import Limits
from kincal.identification.pipeline import identify
total = int(sys.argv[1])
experiment = load_experiment(sys.argv[2])
per_setup = max(1, total // len(experiment.setups))
setups = [dataclasses.replace(e, setup=dataclasses.replace(e.setup, samples=per_setup)) for e in experiment.setups]
scaled = dataclasses.replace(experiment, setups=setups, limits=Limits(readings=max(total + 10, 100000)))
start, cpu = time.perf_counter(), time.process_time()
result = identify(scaled)
seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
print(json.dumps({"seconds": seconds, "cpu": cpu, "readings": int(result.observed.size), "rms": float(result.final.residual_rms),
                  "values": result.values().tolist()}))
"""

CALIBRATE_CHILD = """
import sys
import kincal.identification.limits as limits
defaults = list(limits.Limits.__init__.__defaults__)
defaults[0] = 10 ** 7  # the readings ceiling: a baseline tree's calibrate had neither --max-readings nor room for 3 x 10^5
limits.Limits.__init__.__defaults__ = tuple(defaults)
from kincal.commands.cli import main
sys.exit(main(sys.argv[1:]))
"""

SIMULATE_CHILD = """
import sys
sys.path.insert(0, sys.argv[3])
from simulated_arm import ARM, TIP, random_configurations, realistic_errors, tracker_positions, write_postures
from kincal.model.kinematics import Kinematics
from kincal.serial.calibration import load_serial
count, path = int(sys.argv[1]), sys.argv[2]
machine = load_serial(ARM, TIP)
q = random_configurations(machine, count, count)
positions = tracker_positions(Kinematics(machine), q, realistic_errors(machine), noise_seed=count + 1000)
write_postures(path, machine.actuated, q, positions, "simulated arm6r postures (benchmarks/bench_scale.py)")
"""
"""Writes the CSV of ``count`` postures of ``benchmarks/simulated_arm.py``'s arm: argv ``count path benchmarks-folder``."""


def run_measured(code_tree: Path, argv: list[str], cold: bool = False) -> tuple[dict, float, float, float]:
    """Run ``python argv`` with ``PYTHONPATH=code_tree``, reaped by ``os.wait4``.

    Returns its last JSON line, wall seconds, CPU seconds (user + system, every thread) and its
    own peak RSS (MB). ``cold``: a fresh, empty compile cache (``KINCAL_CACHE_DIR``).
    """
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        env = dict(os.environ, PYTHONPATH=str(code_tree), **({"KINCAL_CACHE_DIR": cache} if cold else {}))
        start = time.perf_counter()
        process = subprocess.Popen([sys.executable, *argv], env=env, stdout=out, stderr=err, text=True, cwd=code_tree)
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - start
        process.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if process.returncode != 0:
        raise RuntimeError(f"{' '.join(argv[:3])} failed ({process.returncode}): {stderr.strip().splitlines()[-1:] or stdout[-300:]}")
    lines = [line for line in stdout.splitlines() if line.startswith("{")]
    return (json.loads(lines[-1]) if lines else {"stdout": stdout}), wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0


def csv_of(count: int, data: Path) -> Path:
    """The simulated arm6r CSV of ``count`` postures (made once, in a child process of this tree)."""
    path = data / f"arm6r_{count}.csv"
    if not path.exists():
        run_measured(REPO, ["-c", SIMULATE_CHILD, str(count), str(path), str(REPO / "benchmarks")])
    return path


def measure(case: str, count: int, code_tree: Path, data: Path, cold: bool) -> dict:
    """One measurement: seconds and CPU seconds (of ``identify``, or the whole calibrate process), peak MB, readings."""
    if case == "ident":
        paper = str(code_tree / "machines" / "tsai_pkm" / "paper_experiment.yaml")
        result, wall, _, peak = run_measured(code_tree, ["-c", IDENT_CHILD, str(count), paper], cold)
        return {"seconds": result["seconds"], "cpu": result["cpu"], "wall": wall, "peak": peak, "readings": result["readings"],
                "rms": result["rms"], "values": result["values"]}
    csv = csv_of(count, data)
    argv = ["-c", CALIBRATE_CHILD, "calibrate", str(code_tree / "machines" / "arm6r" / "arm6r.urdf"), str(csv), "--tip", "tool0", "--noise", "0.015mm"]
    result, wall, cpu, peak = run_measured(code_tree, argv, cold)
    summary = result.get("stdout", "")
    residual = next((line for line in summary.splitlines() if line.startswith("position residual")), "")
    return {"seconds": wall, "cpu": cpu, "wall": wall, "peak": peak, "readings": 3 * count, "summary": residual}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", nargs="+", choices=("ident", "calibrate"), default=["ident", "calibrate"])
    parser.add_argument("--sizes", nargs="+", type=int, default=[100, 1000, 10000, 100000],
                        help="readings (ident) or postures (calibrate)")
    parser.add_argument("--baseline", type=Path, help="a second code tree measured on the same data (e.g. the base commit's worktree)")
    parser.add_argument("--cold", action="store_true", help="every child with an empty compile cache (the first run on a machine)")
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "kincal-bench-scale", help="where the CSVs are kept")
    parser.add_argument("--json", type=Path, help="also write every measurement here")
    args = parser.parse_args()
    args.data.mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; compile cache: {'empty per run' if args.cold else 'the default'}")
    records = []
    for case in args.case:
        what = "identify(), paper experiment, N readings" if case == "ident" else "kincal calibrate arm6r, N postures (3 N readings), whole process"
        print(f"\n{what}")
        header = f"  {'N':>7} {'readings':>9} {'wall s':>8} {'CPU s':>8} {'ms/reading':>11} {'peak MB':>8}"
        if args.baseline:
            header += f" | {'base wall':>9} {'base CPU':>9} {'base MB':>8} {'CPU ratio':>9}"
        print(header, flush=True)
        for count in args.sizes:
            now = measure(case, count, REPO, args.data, args.cold)
            line = (f"  {count:>7} {now['readings']:>9} {now['seconds']:>8.2f} {now['cpu']:>8.2f} {1000 * now['seconds'] / now['readings']:>11.4f} "
                    f"{now['peak']:>8.0f}")
            record = {"case": case, "count": count, "after": now}
            if args.baseline:
                try:
                    base = measure(case, count, args.baseline, args.data, args.cold)
                    line += f" | {base['seconds']:>9.2f} {base['cpu']:>9.2f} {base['peak']:>8.0f} {base['cpu'] / now['cpu']:>8.1f}x"
                    if case == "ident":
                        difference = max(abs(a - b) for a, b in zip(now["values"], base["values"]))
                        line += f"  max |Δe| {difference:.1e}"
                    record["base"] = base
                except RuntimeError as exc:
                    line += f" | baseline failed: {exc}"
            print(line, flush=True)
            records.append(record)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
    if args.json:
        args.json.write_text(json.dumps(records, indent=1, default=lambda v: None if isinstance(v, float) and not math.isfinite(v) else v))


if __name__ == "__main__":
    main()
