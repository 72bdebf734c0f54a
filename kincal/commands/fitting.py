"""The fitting flags every identifying command shares (``run``, ``identify``, ``calibrate``, ``compensate``, ``predict``).

Each flag overrides the experiment file's ``pruning`` and ``fit`` blocks
(``docs/experiment-format.md``); unset flags leave the file's values.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from kincal.errors import ConfigError
from kincal.identification.experiment import Experiment
from kincal.identification.options import LOSSES, PARAMETER_CHOICES, PRIORS, SELECTIONS


def add_fitting_arguments(parser: argparse.ArgumentParser) -> None:
    """``--parameters``, ``--loss``, ``--outlier-k``, ``--select``, ``--cross-validate``, ``--fold-seed`` and the pruning thresholds."""
    group = parser.add_argument_group("fitting (override the experiment's pruning and fit blocks)")
    group.add_argument("--parameters", choices=PARAMETER_CHOICES,
                       help="machine error sources to estimate: auto (the default: full, unless the readings are fewer than 5 per parameter; "
                            "then the fit that predicts best by cross-validation), full (pruned to an identifiable set), "
                            "offsets (joint offsets only), none (registration only: the instruments' own error sources)")
    group.add_argument("--prior", choices=PRIORS,
                       help="tolerance: a maximum a posteriori fit, each error source a zero-mean prior of its tolerance (times --prior-scale)")
    group.add_argument("--prior-scale", type=float, metavar="S", help="the prior's standard deviation in tolerances (default 1)")
    group.add_argument("--loss", choices=LOSSES, help="least squares (linear) or a robust loss that rejects outlier samples")
    group.add_argument("--outlier-k", type=float, metavar="K", help="with a robust loss: reject samples beyond K sigma (default 3)")
    group.add_argument("--select", choices=SELECTIONS,
                       help="cv: choose the pruning tolerance by 5-fold cross-validation (fewer, better-determined parameters when readings are few)")
    group.add_argument("--cross-validate", type=int, metavar="K",
                       help="K-fold cross-validation of registration only, offsets and full (K = number of samples: leave-one-out)")
    group.add_argument("--fold-seed", type=int, metavar="N", help="shuffle of the cross-validation folds (default 0)")
    group.add_argument("--strict", action="store_true",
                       help="the data checks (swapped columns, residuals far above the noise, many outliers, joints outside their limits) are errors: "
                            "exit 1, nothing written")
    group.add_argument("--correlation-tolerance", type=float, metavar="TOL",
                       help="pruning: drop an error source whose effect is within TOL (sine of angle) of the kept ones' (default 1e-3)")
    group.add_argument("--observability-ratio", type=float, metavar="RATIO",
                       help="pruning: drop an error source whose largest effect is below RATIO of the largest (default 0.01)")


def fit_changes(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`FitOptions` fields the fitting flags set (only those given).

    Raises:
        ConfigError: a threshold outside (0, 1), a non-positive outlier threshold.
    """
    changes: dict[str, Any] = {name: getattr(args, name) for name in ("parameters", "loss", "select", "prior") if getattr(args, name) is not None}
    if args.prior_scale is not None:
        if not args.prior_scale > 0.0:
            raise ConfigError(f"--prior-scale takes a positive factor of the tolerances, got {args.prior_scale!r}")
        changes["prior_scale"] = args.prior_scale
    if args.outlier_k is not None:
        if not args.outlier_k > 0.0:
            raise ConfigError(f"--outlier-k takes a positive number of sigma, got {args.outlier_k!r}")
        changes["outlier_k"] = args.outlier_k
    for flag in ("correlation_tolerance", "observability_ratio"):
        value = getattr(args, flag)
        if value is not None:
            if not 0.0 < value < 1.0:
                raise ConfigError(f"--{flag.replace('_', '-')} takes a number in (0, 1), got {value!r}")
            changes[flag] = value
    return changes


def folds(args: argparse.Namespace) -> int | None:
    """``--cross-validate K``, or None.

    Raises:
        ConfigError: K below 2.
    """
    if args.cross_validate is not None and args.cross_validate < 2:
        raise ConfigError(f"--cross-validate takes K >= 2 folds, got {args.cross_validate}")
    return args.cross_validate


def with_fitting(experiment: Experiment, args: argparse.Namespace) -> Experiment:
    """The experiment with the fitting flags applied."""
    changes: dict[str, Any] = {"fit": dataclasses.replace(experiment.fit, **fit_changes(args))}
    if folds(args) is not None:
        changes["cross_validate"] = args.cross_validate
    if args.fold_seed is not None:
        changes["fold_seed"] = args.fold_seed
    return dataclasses.replace(experiment, **changes)
