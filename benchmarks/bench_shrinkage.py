"""Compensation on noisy data: raw least squares against the posterior mean, predicted against simulated.

    python benchmarks/bench_shrinkage.py                  # the paper's three circles, datasheet noise, seeds 1-6
    python benchmarks/bench_shrinkage.py --seeds 1 2 3    # other seeds
    python benchmarks/bench_shrinkage.py --experiment machines/tsai_pkm/paper_experiment.yaml --noise 2

For each seed: the experiment is simulated with the instrument's datasheet noise (times
``--noise``), identified, and every strategy (none, A, B, C; C with the machine's default extra
ES) drives the true machine (the full nonlinear model with the true errors) to the 200
validation poses, once with the raw least-squares values (``shrink=False``) and once with the
posterior mean (the default, ``docs/compensation.md``). Printed, in µm: the validation RMS of
each, the RMS predicted from the identification alone (``predicted_validation_rms``) and the
ideal ball bar's peak-to-valley on each circle; then per strategy the mean ratio to no
compensation, the seeds worse than none, and the seeds whose prediction is within 0.7-1.4 of
the simulated value. The baseline is the raw values in the same run. It asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from kincal.compensation.residual_error import compare_strategies
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import identify

PAPER = Path(__file__).resolve().parent.parent / "machines" / "tsai_pkm" / "paper_experiment.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--experiment", type=Path, default=PAPER)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    parser.add_argument("--noise", default="datasheet", help="datasheet, or a factor of the datasheet noise")
    args = parser.parse_args()
    noise: str | float = args.noise if args.noise == "datasheet" else float(args.noise)
    base = load_experiment(args.experiment)
    rows: dict[tuple[str, str], list[tuple[float, float]]] = {}
    circles: list[str] = []
    start = time.perf_counter()
    for seed in args.seeds:
        identification = identify(dataclasses.replace(base, noise=noise, seed=seed))
        print(f"\nseed {seed}: validation RMS on the true machine / predicted ± sigma, µm; circles p-v, µm")
        for kind, shrink in (("raw", False), ("shrunk", True)):
            for result in compare_strategies(identification, shrink=shrink):
                circles = list(result.circles)
                key = (result.compensation.strategy, kind)
                rows.setdefault(key, []).append((result.validation_rms, result.predicted.rms))
                label = "none" if result.compensation.strategy == "none" else f"{result.compensation.label} {kind}"
                if result.compensation.strategy == "none" and kind == "shrunk":
                    continue
                cells = "".join(f"{c.peak_to_valley * 1e6:>9.1f}" for c in result.circles.values())
                print(f"  {label[:28]:<28} {result.validation_rms * 1e6:>8.2f} / {result.predicted.rms * 1e6:>7.2f} ± {result.predicted.sigma * 1e6:<5.2f}"
                      f"{cells}   ({' '.join(circles)})")
    none = np.array([v for v, _ in rows[("none", "raw")]])
    print(f"\nover seeds {' '.join(map(str, args.seeds))} ({time.perf_counter() - start:.0f} s): validation RMS (µm) of each strategy, its mean"
          " ratio to none, the seeds worse than none, the seeds whose prediction is within 0.7-1.4 of the simulated value")
    print(f"  {'strategy':<10} {'values':<7} {'mean':>8} {'ratio to none':>14} {'worse than none':>16} {'predicted in 0.7-1.4':>21}")
    for (strategy, kind), values in rows.items():
        if strategy == "none" and kind == "shrunk":
            continue
        simulated = np.array([v for v, _ in values])
        predicted = np.array([p for _, p in values])
        ratio = predicted / simulated
        print(f"  {strategy:<10} {kind:<7} {simulated.mean() * 1e6:>8.2f} {np.mean(simulated / none):>14.3f} {int(np.sum(simulated > none)):>16d}"
              f" {int(np.sum((ratio >= 0.7) & (ratio <= 1.4))):>17d} of {len(values)}")


if __name__ == "__main__":
    main()
