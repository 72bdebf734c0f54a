"""How well a fit predicts: residuals per sample, held-out readings, K-fold cross-validation.

A sample is one row of a set-up (a ball-bar length, a tracker point, a motion-capture pose).
Its residual size is the norm of its length readings, ``d_i = |r_i,length|`` (m), and, for
pose readings, of its angle readings (rad); statistics over samples are
``RMS = sqrt(mean d_i^2)`` (FIGAROH's RMSE for positions) and ``max d_i``.

Cross-validation splits the samples into K folds after a seeded shuffle; each fold is
predicted by the whole fit (registration-only fit, pruning, least squares) repeated on the other
folds, for each parameter set (registration only, joint offsets, full geometry), and the
held-out RMS is pooled over every sample. The instruments' closed-form registration of their
set-ups (:meth:`kincal.plugin.instrument.Instrument.register`), which only sets the point the
fit linearises about (the fitted frame errors are free), is made once on all readings.
:func:`select_tolerance` scores pruning tolerances the same way (the weighted residual, ``sqrt(mean (r/σ)^2)``) and picks the best.

Units: SI (m, rad).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from kincal.errors import ConfigError, IdentifiabilityError, KincalError
from kincal.identification.fit import Fit, fit
from kincal.identification.measurement_model import MeasurementModel
from kincal.identification.options import PARAMETER_SET_LABELS, SELECT_FOLDS, SELECT_GRID, FitOptions


def sample_sizes(model: MeasurementModel, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Per sample: the norm of its length residuals (m) and, if any reading is an angle, of its angle residuals (rad)."""
    samples, kinds = model.row_sample, model.row_kind
    count = model.sample_count
    length = np.sqrt(np.bincount(samples, weights=np.where(kinds == "length", residual, 0.0) ** 2, minlength=count))
    if not np.any(kinds == "angle"):
        return length, None
    return length, np.sqrt(np.bincount(samples, weights=np.where(kinds == "angle", residual, 0.0) ** 2, minlength=count))


def statistics(length: np.ndarray, angle: np.ndarray | None) -> dict[str, Any]:
    """``rms``, ``max`` and ``count`` of per-sample sizes (m), and ``angle_rms``, ``angle_max`` (rad or None)."""
    def rms(values: np.ndarray) -> float:
        return float(np.sqrt(np.mean(values**2))) if values.size else math.nan

    return {
        "rms": rms(length), "max": float(length.max()) if length.size else math.nan, "count": int(length.size),
        "angle_rms": None if angle is None else rms(angle), "angle_max": None if angle is None or not angle.size else float(angle.max()),
    }


@dataclass(frozen=True)
class Evaluation:
    """Residuals of the registration-only ("before") and the calibrated ("after") models on some readings.

    Attributes:
        before, after: :func:`statistics` of each.
        distances_before, distances_after: (samples,) per-sample length residual, m.
        angles_before, angles_after: (samples,) per-sample angle residual, rad, or None.
        residual_before, residual_after: the readings minus each model (n,), SI.
        prediction_sigma: (samples,) the standard deviation of the calibrated model's prediction of
            each sample's length readings (m; :func:`prediction_sigma`), or None.
    """

    before: dict[str, Any]
    after: dict[str, Any]
    distances_before: np.ndarray
    distances_after: np.ndarray
    angles_before: np.ndarray | None
    angles_after: np.ndarray | None
    residual_before: np.ndarray
    residual_after: np.ndarray
    prediction_sigma: np.ndarray | None = None


def prediction_sigma(model: MeasurementModel, values: np.ndarray, kept: list[int], covariance: np.ndarray) -> np.ndarray:
    """Per sample, the standard deviation of the predicted length readings from the parameters' covariance (m).

    With ``M_k`` the rows of ``M`` at the identified parameters for the kept columns and ``C``
    their covariance, each reading's variance is ``diag(M_k C M_k^T)``; a sample's is the sum
    over its length readings (the RMS radius of a position's uncertainty).
    """
    _, matrix = model.evaluate(values, with_matrix=True)
    rows = matrix[:, kept]
    variance = np.einsum("ij,jk,ik->i", rows, covariance, rows)
    lengths = np.where(model.row_kind == "length", variance, 0.0)
    return np.sqrt(np.bincount(model.row_sample, weights=lengths, minlength=model.sample_count))


def evaluate(model: MeasurementModel, observed: np.ndarray, before: np.ndarray, after: np.ndarray) -> Evaluation:
    """Residuals of two parameter vectors (full, SI) on ``model``'s readings ``observed`` (full nonlinear model)."""
    residual_before = observed - model.readings(before)
    residual_after = observed - model.readings(after)
    length_b, angle_b = sample_sizes(model, residual_before)
    length_a, angle_a = sample_sizes(model, residual_after)
    return Evaluation(statistics(length_b, angle_b), statistics(length_a, angle_a), length_b, length_a, angle_b, angle_a, residual_before, residual_after)


def fold_indices(count: int, folds: int, seed: int = 0) -> list[np.ndarray]:
    """Samples (0-based) of each of ``folds`` nearly equal folds, after a seeded shuffle.

    Raises:
        ConfigError: not ``2 <= folds <= count``.
    """
    if not 2 <= folds <= count:
        raise ConfigError(f"cross-validation needs 2 <= K <= {count} (the number of samples), got {folds}")
    order = np.random.default_rng(seed).permutation(count)
    return [np.sort(part) for part in np.array_split(order, folds)]


def _fit_part(
    model: MeasurementModel, observed: np.ndarray, sigma: np.ndarray, options: FitOptions, matrix: np.ndarray, nominal: np.ndarray,
    samples: np.ndarray,
) -> Fit:
    part, rows = model.subset(samples)
    return fit(part, observed[rows], sigma[rows], options, matrix=matrix[rows], nominal=nominal[rows], choose_tolerance=select_tolerance)


def _usable(model: MeasurementModel, exclude: np.ndarray | None) -> np.ndarray:
    """The samples a cross-validation trains and scores on: all but ``exclude`` (a robust fit's outliers)."""
    every = np.arange(model.sample_count)
    return every if exclude is None else every[~exclude]


def _held_out_sizes(
    model: MeasurementModel, observed: np.ndarray, sigma: np.ndarray, options: FitOptions, matrix: np.ndarray, nominal: np.ndarray,
    train: np.ndarray, held: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, Fit, np.ndarray]:
    """Fit on ``train``; per held sample its length residual (m), the weighted held residual, the fit, and its training sizes."""
    result = _fit_part(model, observed, sigma, options, matrix, nominal, train)
    values = result.values()
    held_model, held_rows = model.subset(held)
    residual = observed[held_rows] - held_model.readings(values)
    train_model, train_rows = model.subset(train)
    training = sample_sizes(train_model, observed[train_rows] - train_model.readings(values))[0]
    return sample_sizes(held_model, residual)[0], residual / sigma[held_rows], result, training


def select_tolerance(
    model: MeasurementModel, observed: np.ndarray, sigma: np.ndarray, options: FitOptions, matrix: np.ndarray, nominal: np.ndarray,
    untrained: np.ndarray | None = None, grid: Sequence[float] = SELECT_GRID, folds: int = SELECT_FOLDS, seed: int = 1,
) -> tuple[float, dict[float, float]]:
    """The pruning tolerance of ``grid`` with the smallest cross-validated weighted residual.

    Each tolerance is scored by ``folds``-fold cross-validation: ``sqrt(mean (r/σ)^2)`` of the
    held-out readings of every sample. A tolerance for which a fold cannot be fitted scores
    infinity. With ``untrained`` (a mask (samples,): a robust fit's outliers) those samples are
    never trained on but still scored, on the same folds: the score then says whether fitting
    without them predicts every reading, theirs included, better than fitting with them.

    Raises:
        IdentifiabilityError: no tolerance could be fitted on every fold.
    """
    base = replace(options, select="none")
    every = np.arange(model.sample_count) if untrained is None else np.flatnonzero(~untrained)
    parts = fold_indices(model.sample_count, min(folds, model.sample_count), seed)
    scores: dict[float, float] = {}
    for tolerance in grid:
        trial = replace(base, correlation_tolerance=tolerance)
        total, count = 0.0, 0
        try:
            for held in parts:
                _, weighted, _, _ = _held_out_sizes(model, observed, sigma, trial, matrix, nominal, np.setdiff1d(every, held), held)
                total += float(weighted @ weighted)
                count += weighted.size
            scores[tolerance] = math.sqrt(total / count)
        except KincalError:
            scores[tolerance] = math.inf
    best = min(scores, key=scores.__getitem__)
    if not math.isfinite(scores[best]):
        raise IdentifiabilityError(f"select cv: no pruning tolerance of {list(grid)} could be fitted on every one of {len(parts)} folds; add readings")
    return best, scores


@dataclass(frozen=True)
class CrossValidation:
    """K-fold cross-validation of candidate fits (parameter sets, priors).

    Attributes:
        folds: K (K = number of samples is leave-one-out).
        seed: the seed of the shuffle that assigns samples to folds.
        results: per candidate: ``label``, ``rms`` and ``max`` (held-out, pooled over every
            scored sample), ``train_rms`` (mean over folds of the training RMS), ``kept``
            (parameters per fold), ``tolerances`` (the pruning tolerance of each fold: chosen
            inside the fold with ``select = cv``), ``distances`` (per-sample held-out length
            residual, m; 0 for samples not scored).
        excluded: samples neither trained on nor scored (a robust fit's outliers), or None.
    """

    folds: int
    seed: int
    results: dict[str, dict[str, Any]]
    excluded: np.ndarray | None = None

    @property
    def best(self) -> str:
        """The candidate with the smallest held-out RMS (the first of equals)."""
        return min(self.results, key=lambda name: self.results[name]["rms"])


def standard_candidates(options: FitOptions) -> dict[str, tuple[str, FitOptions]]:
    """The fits cross-validation compares: registration only, joint offsets, full geometry, full with the tolerance prior."""
    plain = replace(options, prior="none")
    return {
        "none": (PARAMETER_SET_LABELS["none"], replace(plain, parameters="none")),
        "offsets": (PARAMETER_SET_LABELS["offsets"], replace(plain, parameters="offsets")),
        "full": (PARAMETER_SET_LABELS["full"], replace(plain, parameters="full")),
        "prior": ("full geometry, prior 1 x tolerance", replace(plain, parameters="full", prior="tolerance", prior_scale=1.0)),
    }


def cross_validation(
    model: MeasurementModel, observed: np.ndarray, sigma: np.ndarray, matrix: np.ndarray, nominal: np.ndarray,
    candidates: dict[str, tuple[str, FitOptions]], folds: int, seed: int = 0, exclude: np.ndarray | None = None, tolerant: bool = False,
) -> CrossValidation:
    """K-fold cross-validation (the module docstring) of each candidate ``name: (label, options)``.

    With ``exclude`` (a robust fit's outliers) those samples are neither trained on nor scored
    and the folds are fitted by least squares (see :func:`select_tolerance`). With ``tolerant``
    a candidate that cannot be fitted on some fold scores an infinite RMS (its ``failed`` says
    why) instead of stopping the cross-validation.

    Raises:
        ConfigError: K outside ``[2, samples]``.
        KincalError: a fold could not be fitted (the fold and candidate are named), unless ``tolerant``.
    """
    usable = _usable(model, exclude)
    parts = [usable[part] for part in fold_indices(len(usable), folds, seed)]
    results: dict[str, dict[str, Any]] = {}
    for name, (label, options) in candidates.items():
        trial = replace(options, loss="linear") if exclude is not None else options
        distances = np.zeros(model.sample_count)
        train, kept, tolerances = [], [], []
        for number, held in enumerate(parts):
            try:
                sizes, _, result, training = _held_out_sizes(model, observed, sigma, trial, matrix, nominal, np.setdiff1d(usable, held), held)
            except KincalError as exc:
                message = f"cross-validation fold {number + 1} of {folds} ({label}): {exc.message}"
                if not tolerant:
                    raise type(exc)(message, exc.where) from exc
                results[name] = {"label": label, "rms": math.inf, "max": math.inf, "train_rms": math.nan, "kept": kept, "tolerances": tolerances,
                                 "distances": distances, "failed": message}
                break
            distances[held] = sizes
            train.append(statistics(training, None)["rms"])
            kept.append(len(result.kept))
            tolerances.append(result.options.correlation_tolerance)
        if name in results:  # failed on a fold
            continue
        scored = distances[usable]
        results[name] = {
            "label": label, "rms": float(np.sqrt(np.mean(scored**2))), "max": float(scored.max()),
            "train_rms": float(np.mean(train)), "kept": kept, "tolerances": tolerances, "distances": distances,
        }
    return CrossValidation(folds, seed, results, exclude)


AUTO_READINGS_PER_PARAMETER = 5
"""``parameters: auto`` chooses by cross-validation when the readings are fewer than this many per kept parameter."""
AUTO_PRIOR_SCALES = (1.0, 3.0, 10.0)
AUTO_FOLDS = 5
AUTO_SEED = 2


@dataclass(frozen=True)
class ModelChoice:
    """What ``parameters: auto`` chose, and why.

    Attributes:
        rule: the rule, in words.
        chosen: the label of the chosen fit.
        cross_validation: the cross-validation that chose it (readings few), or None (plenty: full geometry).
    """

    rule: str
    chosen: str
    cross_validation: CrossValidation | None = None


def auto_candidates(options: FitOptions) -> dict[str, tuple[str, FitOptions]]:
    """What ``parameters: auto`` compares: the parameter sets, and the full geometry with priors of :data:`AUTO_PRIOR_SCALES`."""
    plain = replace(options, prior="none")
    out = {name: entry for name, entry in standard_candidates(plain).items() if name != "prior"}
    for scale in AUTO_PRIOR_SCALES:
        out[f"prior_{scale:g}"] = (f"full geometry, prior {scale:g} x tolerance", replace(plain, parameters="full", prior="tolerance", prior_scale=scale))
    return out


def choose_parameters(
    model: MeasurementModel, observed: np.ndarray, sigma: np.ndarray, options: FitOptions, matrix: np.ndarray, nominal: np.ndarray,
    hints: dict[str, str] | None = None,
) -> tuple[FitOptions, ModelChoice, Fit | None]:
    """``parameters: auto``: the full geometry, unless the readings are few; then the fit that predicts best.

    The rule: with ``n`` readings and ``p`` parameters kept by the full fit, ``n >= 5 p`` keeps the
    full geometry (plenty of readings: nothing is lost); otherwise registration only, joint
    offsets, full geometry and the full geometry with the tolerance prior at scales 1, 3 and 10
    are compared by 5-fold cross-validation (pooled held-out RMS per sample; a robust loss's
    outliers of the full fit are neither trained on nor scored) and the best is chosen (the
    simpler of equals).

    Returns:
        The chosen options, the choice, and the full fit when it is the chosen one (else None).
    """
    full_options = replace(options, parameters="full")
    full = fit(model, observed, sigma, full_options, matrix=matrix, nominal=nominal, hints=hints, choose_tolerance=select_tolerance)
    kept = len(full.kept)
    rule = f"{len(observed)} readings for the {kept} parameters of the full geometry"
    if len(observed) >= AUTO_READINGS_PER_PARAMETER * kept:
        return full_options, ModelChoice(f"{rule}, at least {AUTO_READINGS_PER_PARAMETER} each", PARAMETER_SET_LABELS["full"]), full
    exclude = None if options.loss == "linear" or full.inliers.all() else ~full.inliers
    folds = min(AUTO_FOLDS, model.sample_count - (0 if exclude is None else int(exclude.sum())))
    candidates = auto_candidates(options)
    cv = cross_validation(model, observed, sigma, matrix, nominal, candidates, folds, AUTO_SEED, exclude, tolerant=True)
    best = cv.best
    if not math.isfinite(cv.results[best]["rms"]):
        raise IdentifiabilityError(f"parameters: auto: no candidate could be fitted on every fold ({cv.results[best]['failed']}); choose the parameters")
    label, chosen = candidates[best]
    return (
        chosen,
        ModelChoice(f"{rule}, fewer than {AUTO_READINGS_PER_PARAMETER} each: chosen by {folds}-fold cross-validation", label, cv),
        full if best == "full" else None,
    )
