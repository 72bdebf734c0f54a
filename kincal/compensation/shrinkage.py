"""What the NC is given from a noisy identification: the posterior mean under a prior fitted to the data.

The least-squares estimate ``v`` of the kept parameters (the pipeline's ``final.values``, with
covariance ``C = final.covariance``) is unbiased, but a value whose sigma is as large as itself
is mostly noise: written into the NC in full, it moves the tool by that noise everywhere in the
workspace. Under a prior ``e ~ N(0, T)`` the estimate that minimises the *expected* residual
``E |G (e - ẽ)|²`` for any linear map ``G`` (the tool position error over the validation poses,
the readings of any set-up) is the posterior mean

    ẽ = m = T (C + T)^-1 v,          posterior covariance  P = T - T (C + T)^-1 T

(the minimiser of a quadratic loss is the posterior mean, whatever ``G``). kincal does not
invent ``T``: it takes the prior variances that best explain the estimate itself,
*automatic relevance determination* (empirical Bayes, type-II maximum likelihood):

    T = diag(τ_j²),   τ² = argmax  log N(v; 0, C + T)   over τ_j² >= 0

maximised one coordinate at a time, in closed form (Tipping and Faul, 2003): with ``S_-j`` the
matrix ``C + T`` without ``τ_j²``, ``a_j = (S_-j^-1)_jj`` and ``b_j = (S_-j^-1 v)_j``,

    τ_j² = (b_j² - a_j) / a_j²   if b_j² > a_j,   else 0.

For uncorrelated estimates (``C`` diagonal) ``a_j = 1/σ_j²`` and ``b_j = v_j/σ_j²``, so
``τ_j² = max(0, v_j² - σ_j²)`` and the posterior mean is the positive-part shrinkage

    ẽ_j = v_j · max(0, 1 - σ_j²/v_j²).

With correlations, a parameter whose best prior variance is 0 is *left out* (written as 0) and
the others are the posterior mean given that it is 0: a combination of two ill-determined
parameters that the data do fix survives, where shrinking each alone would destroy it.

Under the fit's ``prior: tolerance`` the values are already posterior means (a zero-mean
Gaussian of standard deviation ``prior_scale · tolerance`` per ES) and ``C`` is the posterior
covariance: they are written as estimated, never shrunk twice (:func:`posterior`).

Units: SI (the parameters' own, m or rad).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from kincal.identification.pipeline import Identification
from kincal.model.parameters import Parameter

RULES = ("relevance", "tolerance prior", "raw")
"""How the written values were obtained: ``relevance`` (the posterior mean under the prior fitted
by automatic relevance determination), ``tolerance prior`` (the fit's own MAP values, already
posterior means), ``raw`` (the least-squares values as they are)."""

MAX_SWEEPS = 200
"""Most sweeps of one coordinate ascent over the prior variances (the paper's case with noise: 5 to 30)."""

SWEEP_TOLERANCE = 1e-6
"""The ascent stops when no shrinkage factor ``t_j / (1 + t_j)`` (``t = τ²/σ²``; the factor of an
uncorrelated estimate) moves by more than this in a sweep."""

DETERMINED = 1e3
"""A value more than this many sigmas from zero is determined: flat prior, not shrunk (:func:`relevance_prior`)."""

SHRUNK_BY = 1e-3
"""A written value within this fraction of the raw one is reported as kept, not shrunk."""


@dataclass(frozen=True)
class ShrunkValue:
    """One kept parameter: what was estimated, what the NC is given, and why (SI).

    Attributes:
        column: its position in the experiment's parameter vector.
        name: its name.
        raw: the least-squares (or MAP) value.
        sigma: its standard deviation.
        written: the posterior mean that the NC is given (when the strategy writes it).
        prior_sigma: ``τ``, the prior's standard deviation fitted to the data (0: left out;
            None under the fit's own prior or for raw values).
        reason: one line for a person.
    """

    column: int
    name: str
    raw: float
    sigma: float
    written: float
    prior_sigma: float | None
    reason: str


@dataclass(frozen=True, eq=False)
class Shrinkage:
    """The posterior of the kept parameters from which the NC's values are taken.

    Attributes:
        rule: one of :data:`RULES`.
        kept: the kept columns (the experiment's parameter positions).
        raw: (k,) the fit's values ``v``.
        covariance: (k, k) their covariance ``C``.
        mean: (k,) the posterior mean ``m`` (the values written).
        posterior_covariance: (k, k) ``P``.
        prior_variance: (k,) ``τ²`` (``relevance``), or None.
        sweeps: the coordinate-ascent sweeps made, both starts (0 unless ``relevance``).
        entries: per kept parameter its :class:`ShrunkValue`.
    """

    rule: str
    kept: list[int]
    raw: np.ndarray
    covariance: np.ndarray
    mean: np.ndarray
    posterior_covariance: np.ndarray
    prior_variance: np.ndarray | None = None
    sweeps: int = 0
    entries: list[ShrunkValue] = field(default_factory=list)

    def values(self, size: int) -> np.ndarray:
        """The full parameter vector (size,) of the posterior mean, zero off the kept columns."""
        e = np.zeros(size)
        e[self.kept] = self.mean
        return e

    def entry(self, column: int) -> ShrunkValue | None:
        """The record of one column, or None when it was not kept."""
        return next((s for s in self.entries if s.column == column), None)

    @property
    def left_out(self) -> list[str]:
        """Names of the parameters written as 0 because the data do not tell them from 0."""
        return [s.name for s in self.entries if s.prior_sigma == 0.0]


def relevance_prior(values: np.ndarray, covariance: np.ndarray) -> tuple[np.ndarray, int]:
    """The prior variances ``τ²`` (k,) that maximise ``log N(v; 0, C + diag(τ²))``, and the sweeps made.

    Coordinate ascent in closed form (module docstring), in units of each value's sigma
    (``z = v/σ``, ``R = C/(σ σᵀ)``, ``t = τ²/σ²``). ``S^-1 = (R + diag(t))^-1`` is computed at
    the start of every sweep and updated by Sherman-Morrison after each coordinate;
    ``a_j = s_jj / (1 - t_j s_jj)`` and ``b_j = (S^-1 z)_j / (1 - t_j s_jj)``.

    A parameter more than :data:`DETERMINED` of its sigmas from zero is *determined*: its prior
    is flat (``τ² = ∞``; its shrinkage factor would be above ``1 - 1/DETERMINED²`` anyway) and,
    the likelihood of the others being then that of their own block ``C_RR``, it takes no part
    in the ascent (this keeps ``t`` moderate: a noise-free fit has ``|z|`` of 10⁹).

    Each step cannot decrease the likelihood; an ascent stops when no shrinkage factor
    ``t_j / (1 + t_j)`` moves by more than :data:`SWEEP_TOLERANCE`, after :data:`MAX_SWEEPS` at
    the latest. The likelihood can have several maxima (which parameters are left out): the
    ascent starts twice, from no prior (``t = 0``) and from the per-parameter rule
    ``t_j = max(0, z_j² - 1)``, and the higher maximum is kept (on the paper's case with the
    datasheet noise the second start finds a higher one in 2 seeds of 20, which leaves in
    a true 50 µm error that the first left out). A parameter with zero sigma (an exact fit)
    is determined too.
    """
    values = np.asarray(values, dtype=float)
    sigma = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    k = len(values)
    variance = np.full(k, np.inf)
    if not k or not np.all(sigma > 0.0):
        return variance, 0
    z = values / sigma
    rest = np.flatnonzero(np.abs(z) <= DETERMINED)
    if not len(rest):
        return variance, 0
    z = z[rest]
    correlation = (covariance / np.outer(sigma, sigma))[np.ix_(rest, rest)]
    best, best_likelihood, sweeps = np.zeros(len(rest)), -np.inf, 0
    for start in (np.zeros(len(rest)), np.maximum(z * z - 1.0, 0.0)):
        t, made = _ascend(correlation, z, start)
        sign, log_det = np.linalg.slogdet(correlation + np.diag(t))
        likelihood = -0.5 * (log_det + z @ np.linalg.solve(correlation + np.diag(t), z)) if sign > 0 else -np.inf
        sweeps += made
        if best_likelihood == -np.inf or likelihood > best_likelihood + 1e-12 * abs(best_likelihood):
            best, best_likelihood = t, likelihood
    variance[rest] = best * sigma[rest] ** 2
    return variance, sweeps


def _ascend(correlation: np.ndarray, z: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, int]:
    """:func:`relevance_prior`'s coordinate ascent from ``start`` (scaled ``t``); the scaled ``t`` and the sweeps made."""
    t = np.array(start, dtype=float)
    sweeps = 0
    for sweeps in range(1, MAX_SWEEPS + 1):
        inverse = np.linalg.inv(correlation + np.diag(t))
        u = inverse @ z
        change = 0.0
        for j in range(len(t)):
            sjj = inverse[j, j]
            scale = 1.0 - t[j] * sjj  # 1 / (1 + t_j a_j), in (0, 1]
            a, b = sjj / scale, u[j] / scale
            new = (b * b - a) / (a * a) if b * b > a else 0.0
            delta = new - t[j]
            if delta:
                change = max(change, abs(new / (1.0 + new) - t[j] / (1.0 + t[j])))
                column = inverse[:, j].copy()
                factor = delta / (1.0 + delta * sjj)
                inverse -= factor * np.outer(column, column)
                u -= (factor * u[j]) * column
                t[j] = new
        if change <= SWEEP_TOLERANCE:
            break
    return t, sweeps


def relevance_posterior(values: np.ndarray, covariance: np.ndarray, prior_variance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The posterior mean ``m`` (k,) and covariance ``P`` (k, k) of ``e`` given ``v ~ N(e, C)`` and ``e ~ N(0, diag(τ²))``.

    In precision form, stable for prior variances from 0 (the parameter is pinned at 0) to
    infinity (a flat prior): on the active set ``A`` (``τ² > 0``), with ``Λ = C^-1``,

        P_AA = (Λ_AA + diag(1/τ_A²))^-1,   m_A = P_AA (Λ v)_A,   m, P = 0 elsewhere.
    """
    values = np.asarray(values, dtype=float)
    k = len(values)
    mean, posterior_cov = np.zeros(k), np.zeros((k, k))
    sigma = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    if not np.all(sigma > 0.0):
        return values.copy(), np.array(covariance, dtype=float)
    active = np.flatnonzero(prior_variance > 0.0)
    if not len(active):
        return mean, posterior_cov
    precision = np.linalg.inv(covariance / np.outer(sigma, sigma))  # of the scaled values z = v/σ
    s = sigma[active]
    with np.errstate(divide="ignore"):
        inverse_prior = np.where(np.isinf(prior_variance[active]), 0.0, s**2 / prior_variance[active])
    posterior_scaled = np.linalg.inv(precision[np.ix_(active, active)] + np.diag(inverse_prior))
    mean[active] = s * (posterior_scaled @ (precision[active] @ (values / sigma)))
    posterior_cov[np.ix_(active, active)] = posterior_scaled * np.outer(s, s)
    return mean, posterior_cov


def _reason(raw: float, sigma: float, written: float, prior_variance: float | None, rule: str) -> str:
    ratio = abs(raw) / sigma if sigma > 0.0 else float("inf")
    if rule == "tolerance prior":
        return f"already a posterior mean (prior: tolerance): written as estimated (|v| = {ratio:.3g} σ)"
    if rule == "raw":
        return f"least-squares value written as estimated (|v| = {ratio:.3g} σ)"
    if sigma == 0.0:
        return "kept: exact fit (zero sigma)"
    if prior_variance == 0.0:
        return f"left out: not told from 0 (|v| = {ratio:.3g} σ)"
    if prior_variance == np.inf:
        return f"kept: determined (|v| = {ratio:.3g} σ)"
    change = (written - raw) / raw if raw else 0.0
    if abs(change) < SHRUNK_BY:
        return f"kept (|v| = {ratio:.3g} σ)"
    if change < 0.0 and written * raw >= 0.0:
        return f"shrunk by {-change * 100:.3g} % (|v| = {ratio:.3g} σ)"
    return f"moved by {change * 100:+.3g} % with the ES left out, which it is correlated with (|v| = {ratio:.3g} σ)"


def posterior(
    values: np.ndarray, covariance: np.ndarray, kept: Sequence[int], parameters: Sequence[Parameter], rule: str = "relevance",
) -> Shrinkage:
    """The posterior of the kept parameters by ``rule`` (:data:`RULES`), with a record per parameter.

    Args:
        values: (k,) the fit's values of the kept columns.
        covariance: (k, k) their covariance.
        kept: the kept columns.
        parameters: the experiment's parameters (for the names).
        rule: ``relevance`` (shrink: :func:`relevance_prior`, :func:`relevance_posterior`),
            ``tolerance prior`` (the values already are posterior means: ``m = v``, ``P = C``),
            ``raw`` (``m = v``, ``P = C``: a flat prior).
    """
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r}; available: {', '.join(RULES)}")
    values = np.asarray(values, dtype=float)
    covariance = np.asarray(covariance, dtype=float)
    prior_variance, sweeps = None, 0
    if rule == "relevance":
        prior_variance, sweeps = relevance_prior(values, covariance)
        mean, posterior_cov = relevance_posterior(values, covariance, prior_variance)
    else:
        mean, posterior_cov = values.copy(), covariance.copy()
    sigma = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    entries = [
        ShrunkValue(
            int(j), parameters[j].name, float(values[k]), float(sigma[k]), float(mean[k]),
            None if prior_variance is None else float(np.sqrt(prior_variance[k])),
            _reason(values[k], sigma[k], mean[k], None if prior_variance is None else prior_variance[k], rule),
        )
        for k, j in enumerate(kept)
    ]
    return Shrinkage(rule, [int(j) for j in kept], values, covariance, mean, posterior_cov, prior_variance, sweeps, entries)


def fit_prior_rule(identification: Identification) -> str:
    """``tolerance prior`` when the identification's fit was a MAP fit with the tolerance prior, else ``relevance``."""
    return "tolerance prior" if getattr(identification.options, "prior", "none") == "tolerance" else "relevance"


def shrink(identification: Identification, rule: str | None = None) -> Shrinkage:
    """The posterior of an identification's kept parameters (``final.values``, ``final.covariance``).

    ``rule`` None: ``tolerance prior`` for a fit with ``prior: tolerance`` (its values are
    already posterior means), else ``relevance`` (the module docstring).
    """
    rule = rule or fit_prior_rule(identification)
    final = identification.final
    return posterior(final.values, final.covariance, identification.pruning.kept, identification.experiment.parameters, rule)
