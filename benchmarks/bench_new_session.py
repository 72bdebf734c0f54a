"""Does the default hold on another day? Every fitting option trained on part of a data file, scored as a new session on the rest.

    python benchmarks/bench_new_session.py                       # TIAGo, 12 splits of 25 / 12 postures (about 5 minutes)
    python benchmarks/bench_new_session.py --splits 4            # quicker
    python benchmarks/bench_new_session.py --urdf R.urdf --csv P.csv --tip TOOL --noise "0.01 mm"   # your own robot

One file is one measurement session, so another day is simulated by splitting it: each split
(seeded) trains every option on ``--train`` postures and scores the others as a **new session**
(``--validate-new-session``: the instrument frame and target registered again on them alone, the
calibrated robot held fixed), the way a user re-measuring on another day would. The figures are
per posture (RMS of the 3-D distance), mm: for each option the mean over splits, its mean ratio
to the best option of each split, and how often it was that split's best; for the default
(``parameters: auto``), what it chose. The times are in-process seconds per calibration, with
their ratio to the full geometry's plain least squares timed in the same run.

The split is within one session, so it cannot show drift between days (thermal state, a
re-mounted arm): a real second session is the better test, and the same command scores one
(``kincal calibrate ... --validate-new-session OTHER_DAY.csv``). Figures: benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kincal.files.units import parse_quantity  # noqa: E402
from kincal.identification.options import FitOptions  # noqa: E402
from kincal.model.kinematics import Kinematics  # noqa: E402
from kincal.serial.calibration import SerialOptions, calibrate, load_serial  # noqa: E402

TIAGO = REPO.parent / "shared" / "datasets" / "tiago-mocap"


def options_compared(default: FitOptions) -> dict[str, FitOptions]:
    """The default and each option a user can pick on the command line."""
    full = dataclasses.replace(default, parameters="full", prior="none", select="none", loss="linear")
    options = {"the default (parameters: auto)": default,
               "registration only": dataclasses.replace(full, parameters="none"),
               "joint offsets": dataclasses.replace(full, parameters="offsets"),
               "full geometry": full}
    for scale in (1.0, 3.0, 10.0, 30.0):
        options[f"full geometry, prior {scale:g} x tolerance"] = dataclasses.replace(full, prior="tolerance", prior_scale=scale)
    options["full geometry, --loss huber"] = dataclasses.replace(full, loss="huber")
    options["full geometry, --select cv"] = dataclasses.replace(full, select="cv")
    return options


def split_files(csv: Path, train: int, seed: int, folder: Path) -> tuple[Path, Path]:
    """The postures file split at random into ``train`` rows and the rest (comment lines and header kept)."""
    lines = csv.read_text(encoding="utf-8").splitlines()
    head = [line for line in lines if line.startswith("#")]
    rows = [line for line in lines if line and not line.startswith("#")]
    header, data = rows[0], rows[1:]
    order = np.random.default_rng(seed).permutation(len(data))
    parts = []
    for name, chosen in (("train", np.sort(order[:train])), ("held", np.sort(order[train:]))):
        path = folder / f"{name}_{seed}.csv"
        path.write_text("\n".join(head + [header] + [data[i] for i in chosen]) + "\n", encoding="utf-8")
        parts.append(path)
    return parts[0], parts[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urdf", type=Path, default=TIAGO / "tiago.urdf")
    parser.add_argument("--csv", type=Path, default=TIAGO / "train.csv")
    parser.add_argument("--tip", default="wrist_ft_tool_link")
    parser.add_argument("--noise", default="0.2 mm", help="the instrument's stated noise (default 0.2 mm, motion capture)")
    parser.add_argument("--train", type=int, default=25, help="postures trained on in each split (default 25)")
    parser.add_argument("--splits", type=int, default=12)
    args = parser.parse_args()
    kinematics = Kinematics(load_serial(args.urdf, args.tip))
    base = SerialOptions(noise=parse_quantity(args.noise, "length", "--noise"))
    compared = options_compared(base.fit)
    scores: dict[str, list[float]] = {name: [] for name in compared}
    times: dict[str, list[float]] = {name: [] for name in compared}
    chosen: list[str] = []
    with tempfile.TemporaryDirectory() as folder:
        for seed in range(args.splits):
            train, held = split_files(args.csv, args.train, seed, Path(folder))
            for name, fit in compared.items():
                start = time.perf_counter()
                result = calibrate(args.urdf, train, tip=args.tip, options=dataclasses.replace(base, fit=fit),
                                   validate_new_session=held, kinematics=kinematics).identification
                times[name].append(time.perf_counter() - start)
                scores[name].append(result.validations[0].evaluation.after["rms"])
                if fit is base.fit:
                    chosen.append(result.choice.chosen if result.choice else result.options.parameters)
            line = ", ".join(f"{name.split(' (')[0]} {values[-1] * 1e3:.3f}" for name, values in scores.items())
            print(f"split {seed}: {line}", flush=True)
    table = np.array([scores[name] for name in compared])  # options x splits
    best = table.min(axis=0)
    reference = statistics.median(times["full geometry"])
    print(f"\n{args.splits} splits of {args.csv.name}: {args.train} postures trained on, the rest scored as a new session (mm per posture)\n")
    print("| option | new-session RMS, mean | ratio to the split's best, mean | best in | time s (ratio) |")
    print("|---|---:|---:|---:|---:|")
    for k, name in enumerate(compared):
        seconds = statistics.median(times[name])
        print(f"| {name} | {table[k].mean() * 1e3:.3f} | {np.mean(table[k] / best):.3f} | {int(np.sum(table[k] == best))} | "
              f"{seconds:.2f} ({seconds / reference:.1f}) |")
    means = table.mean(axis=1)
    default = list(compared).index("the default (parameters: auto)")
    print(f"\nthe default's mean {means[default] * 1e3:.3f} mm against the best option's mean {means.min() * 1e3:.3f} mm "
          f"({list(compared)[int(np.argmin(means))]}): ratio {means[default] / means.min():.3f}")
    print("the default chose: " + ", ".join(f"{label} x{chosen.count(label)}" for label in sorted(set(chosen))))


if __name__ == "__main__":
    main()
