"""Every fitting option on the TIAGo motion-capture data: training, K-fold and leave-one-out held-out RMS, time.

    python benchmarks/bench_fit_options.py            # 5-fold and leave-one-out (about 2 minutes: select cv refits 30 times a fold)
    python benchmarks/bench_fit_options.py --folds 5  # 5-fold only

All options are cross-validated on the same folds (seed 0) of the 37 postures; the figures are
per posture (RMS of the 3-D distance), mm. The default's own choice (``parameters: auto``) is
timed as the whole ``calibrate`` call. Figures: docs/fitting.md, benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from kincal.identification.validation import cross_validation  # noqa: E402
from kincal.model.kinematics import Kinematics  # noqa: E402
from kincal.serial.calibration import SerialOptions, calibrate, load_serial  # noqa: E402

TIAGO = REPO.parent / "shared" / "datasets" / "tiago-mocap"
TIP = "wrist_ft_tool_link"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folds", type=int, nargs="+", default=[5, 37], help="K of each cross-validation (37: leave-one-out)")
    args = parser.parse_args()
    kinematics = Kinematics(load_serial(TIAGO / "tiago.urdf", TIP))
    start = time.perf_counter()
    default = calibrate(TIAGO / "tiago.urdf", TIAGO / "train.csv", TIP, kinematics=kinematics).identification
    default_time = time.perf_counter() - start
    full = dataclasses.replace(default.options, parameters="full", prior="none", select="none", loss="linear")
    options = {
        "registration only": dataclasses.replace(full, parameters="none"),
        "joint offsets": dataclasses.replace(full, parameters="offsets"),
        "full geometry": full,
        "full geometry, prior 1 x tolerance": dataclasses.replace(full, prior="tolerance", prior_scale=1.0),
        f"the default's choice ({default.choice.chosen})": default.options,
        "full geometry, --select cv": dataclasses.replace(full, select="cv"),
        "full geometry, --loss huber": dataclasses.replace(full, loss="huber"),
        "full geometry, --select cv --loss huber": dataclasses.replace(full, select="cv", loss="huber"),
    }
    print(f"default calibrate (parameters: auto): {default_time:.2f} s in-process; chose {default.choice.chosen}\n")

    def cross_validated(label: str, fit, folds: int) -> tuple[float, float]:
        """The K-fold RMS per posture (m) of one fit and its time (s)."""
        start = time.perf_counter()
        cv = cross_validation(default.model, default.observed, default.sigma, default.matrix, default.nominal, {"x": (label, fit)}, folds, 0)
        return cv.results["x"]["rms"], time.perf_counter() - start

    baseline = {k: cross_validated("full geometry", full, k)[1] for k in args.folds}  # the ratios' baseline, this process
    print("time ratios: against the full geometry's plain least squares on the same folds, timed first: "
          + ", ".join(f"{k} folds {seconds:.2f} s" for k, seconds in baseline.items()) + "\n")
    header = "| fit | training | " + " | ".join(f"{'leave-one-out' if k == 37 else f'{k}-fold'} (time, ratio)" for k in args.folds) + " |"
    print(header)
    print("|" + "---|" * (2 + len(args.folds)))
    for label, fit in options.items():
        trained = calibrate(TIAGO / "tiago.urdf", TIAGO / "train.csv", TIP, SerialOptions(fit=fit), kinematics=kinematics).identification
        cells = [label, f"{trained.training.after['rms'] * 1e3:.3f}"]
        for folds in args.folds:
            rms, seconds = cross_validated(label, fit, folds)
            cells.append(f"{rms * 1e3:.3f} ({seconds:.2f} s, {seconds / baseline[folds]:.2f}x)")
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
