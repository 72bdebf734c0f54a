"""Least squares for the kept parameters: linear (the paper's), then nonlinear refinement.

Both weigh each reading by its device noise ``σ_i``: with ``W = diag(1/σ)``, ``J = W M`` and
``r = W (y - M x)``,

    x = argmin |r|^2,    s^2 = |r|^2 / (m - n),    cov(x) = s^2 (J^T J)^-1

``s^2`` is the residual variance (about 1 when the noise model is right), so the standard
deviations scale with the noise actually present, not only with the datasheet. ``(J^T J)^-1``
is formed from the SVD of the column-scaled ``J`` for accuracy.

The nonlinear refinement minimises the same weighted residual on the full model (Newton-solved
kinematics, exact instrument equations), with the exact ``M`` at the current estimate as
Jacobian, starting from the linear solution. That start is already within the linearisation
error of the solution, so plain Gauss-Newton steps ``δ = -argmin |J δ + f|`` (``f`` the weighted
model-minus-readings, ``J`` its Jacobian; a least-squares solve after a QR, :func:`tall_lstsq`)
are taken first, each evaluating readings and ``M`` at one new point (one forward solve); should
a step not lower the cost, scipy's trust-region ``least_squares(method="trf")`` (a damped
Gauss-Newton of the Levenberg-Marquardt family) takes over from the last point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kincal.errors import IdentifiabilityError, SolverError
from kincal.identification.observability import tall_lstsq, triangle

XTOL = 1e-10
"""The refinement stops when a step changes the parameters by less than this fraction of their norm."""
FTOL = 1e-14
"""... or lowers the weighted cost by less than this fraction of it."""


@dataclass(frozen=True)
class Estimate:
    """The solution of a least-squares identification.

    Attributes:
        values: the estimated parameters (SI), in the order of the kept columns.
        covariance: their covariance (SI^2).
        residual: the unweighted residual readings ``y - model`` (SI).
        residual_variance: ``s^2`` of the weighted residual.
        iterations: solver iterations (1 for the linear solve).
    """

    values: np.ndarray
    covariance: np.ndarray
    residual: np.ndarray
    residual_variance: float
    iterations: int

    @property
    def sigma(self) -> np.ndarray:
        """Standard deviation of each value (SI)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def residual_rms(self) -> float:
        """RMS of the unweighted residual readings (SI)."""
        return float(np.sqrt(np.mean(self.residual**2))) if self.residual.size else 0.0


def _covariance(weighted: np.ndarray, residual_variance: float) -> np.ndarray:
    scale = np.sqrt(np.einsum("ij,ij->j", weighted, weighted))  # column norms, without a copy of the matrix
    if np.any(scale == 0.0):
        raise IdentifiabilityError("a kept parameter has a zero column in M")
    _, s, vt = np.linalg.svd(triangle(weighted) / scale, full_matrices=False)  # R of J D is R(J) D: scaled after the QR
    if s[-1] <= s[0] * 1e-14:
        raise IdentifiabilityError(f"the kept parameters are rank deficient (condition number {s[0] / max(s[-1], 1e-300):.2e})")
    inverse = (vt.T / s**2) @ vt
    return residual_variance * inverse / np.outer(scale, scale)


def _variance(weighted_residual: np.ndarray, parameters: int) -> float:
    freedom = weighted_residual.size - parameters
    if freedom <= 0:
        raise IdentifiabilityError(f"{weighted_residual.size} readings cannot identify {parameters} parameters; add readings")
    return float(weighted_residual @ weighted_residual / freedom)


def _posterior(weighted: np.ndarray, weighted_residual: np.ndarray, prior: np.ndarray, noise_scale: float = 1.0) -> tuple[np.ndarray, float]:
    """Posterior covariance and ``s^2`` of a fit with a zero-mean prior of standard deviations ``prior``.

    With ``A = J^T J`` (``J = W M``) and ``P = diag(prior)``: the effective number of parameters
    is ``p_eff = tr((A + P^-2)^-1 A)``, ``s^2 = |r|^2 / (m - p_eff)``, and the covariance is
    ``(A / s^2 + P_0^-2)^-1`` with ``P_0 = ŝ P`` the prior before the noise scale ``ŝ`` of
    :func:`noise_scale` divided it, formed as ``P_0 (P_0 A P_0 / s^2 + I)^-1 P_0`` for accuracy.
    """
    scaled = weighted * prior  # J P
    a = scaled.T @ scaled
    identity = np.eye(len(prior))
    effective = float(np.trace(np.linalg.solve(a + identity, a)))
    freedom = weighted_residual.size - effective
    if freedom <= 0:
        raise IdentifiabilityError(f"{weighted_residual.size} readings cannot identify {effective:.1f} effective parameters; add readings")
    variance = float(weighted_residual @ weighted_residual / freedom)
    original = prior * noise_scale
    return original[:, None] * np.linalg.inv(a * noise_scale**2 / variance + identity) * original[None, :], variance


def solve_linear(
    matrix: np.ndarray, observed: np.ndarray, sigma: np.ndarray, prior: np.ndarray | None = None, noise_scale: float = 1.0,
) -> Estimate:
    """Weighted linear least squares ``observed ≈ matrix · x`` (see the module docstring).

    With a ``prior`` (standard deviations ``p_j`` of a zero-mean Gaussian prior on each
    parameter) the estimate is the maximum a posteriori one, ``argmin |W (y - M x)|^2 + |x / p|^2``,
    and the covariance the posterior's (:func:`_posterior`).

    Args:
        matrix: ``M`` restricted to the kept parameters (m x n).
        observed: the readings minus the nominal readings (m,).
        sigma: the 1-sigma noise of each reading (m,).
        prior: the prior's standard deviation of each parameter (n,), SI, or None.
        noise_scale: ``ŝ`` (:func:`noise_scale`) when ``prior`` is the tolerance prior divided by it:
            the covariance is then the posterior's with the noise ``ŝ σ`` and the prior ``ŝ p``.
    """
    weighted = matrix / sigma[:, None]
    if prior is not None:
        stacked = np.vstack([weighted * prior, np.eye(len(prior))])
        values = tall_lstsq(stacked, np.concatenate([observed / sigma, np.zeros(len(prior))])) * prior
        residual = observed - matrix @ values
        covariance, variance = _posterior(weighted, residual / sigma, prior, noise_scale)
        return Estimate(values, covariance, residual, variance, 1)
    scale = np.linalg.norm(weighted, axis=0)
    values = tall_lstsq(weighted / scale, observed / sigma) / scale
    residual = observed - matrix @ values
    variance = _variance(residual / sigma, matrix.shape[1])
    return Estimate(values, _covariance(weighted, variance), residual, variance, 1)


NOISE_SCALE_ROUNDS = 50
"""Fixed-point rounds of :func:`noise_scale` at most (it settles in 5-15 on real data)."""


def noise_scale(matrix: np.ndarray, observed: np.ndarray, sigma: np.ndarray, prior: np.ndarray) -> float:
    """The noise scale ``ŝ`` the readings show under a prior: the fixed point ``ŝ = s(ŝ)`` of the MAP fit.

    A prior weighs the readings against the tolerances, so the fit depends on the stated noise
    ``σ`` unless that is right: the cost ``|W (y - M x)|^2 / ŝ^2 + |x / p|^2`` uses the noise the
    residuals show, ``ŝ σ``. ``ŝ`` solves ``ŝ^2 = s^2(ŝ) = |W r(ŝ)|^2 / (m - p_eff(ŝ))`` with
    ``r(ŝ)`` the residual of the MAP fit with prior ``p / ŝ`` (:func:`solve_linear`), iterated
    from ``ŝ = 1``. The estimate is then the same whatever global factor the noise was stated
    with (a mis-stated datasheet cannot flip the choice of a prior), and equals the stated-noise
    MAP where the residuals match the noise (``ŝ = 1``).

    Raises:
        IdentifiabilityError: too few readings for the effective parameters.
    """
    scale = 1.0
    for _ in range(NOISE_SCALE_ROUNDS):
        updated = math.sqrt(solve_linear(matrix, observed, sigma, prior / scale).residual_variance)
        if abs(updated - scale) <= 1e-4 * scale or updated <= 0.0:
            return max(updated, 1e-12)
        scale = updated
    return scale


def refine_nonlinear(
    residual_and_jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], start: np.ndarray, scale: np.ndarray,
    sigma: np.ndarray, max_iterations: int = 50, prior: np.ndarray | None = None, residual: Callable[[np.ndarray], np.ndarray] | None = None,
    approximate: np.ndarray | None = None, noise_scale: float = 1.0,
) -> Estimate:
    """Gauss-Newton on the full model from the linear solution, the trust region should a step fail (module docstring).

    Args:
        residual_and_jacobian: ``x -> (y - model(x), d model / dx)`` (unweighted, SI).
        start: the start values (the linear estimate).
        scale: typical size of each parameter (its tolerance), for the solver's scaling.
        sigma: the 1-sigma noise of each reading.
        max_iterations: the most model evaluations (each also evaluates the Jacobian).
        prior: the standard deviation of a zero-mean prior on each parameter, or None: the
            maximum a posteriori estimate, ``|W r|^2 + |x / p|^2`` minimised (:func:`solve_linear`).
        residual: ``x -> y - model(x)`` alone, cheaper than ``residual_and_jacobian``: then the
            trust region's trial points are evaluated by it, and the Jacobian only at the points
            it accepts (a rejected trial step costs no Jacobian); a Gauss-Newton step evaluates
            both at once.
        approximate: an approximation of ``d model / dx`` at ``start`` (the ``M`` the linear
            solution was solved with): the first step is taken with it (a chord step), so that
            no ``M`` is evaluated at the start; every later step, and the test that the
            solution is reached, use the exact one.

    It stops when a step would change the parameters by less than ``XTOL`` of their norm,
    ``|δ| < XTOL (XTOL + |x|)``, or would lower the linearised cost by less than ``FTOL`` of the
    cost, ``|f|^2 - |f + J δ|^2 = |J δ|^2 <= FTOL |f|^2`` (the Gauss-Newton decrement: such a step
    is below the cost's round-off, and taking it could only hand a converged fit to the trust
    region on a rounding-level rise of the cost); then the step is not taken: the point where
    readings and ``M`` were last evaluated is the estimate. It also stops when a step lowered the
    cost by less than ``FTOL`` of it. A chord step that fails to lower the cost is retried with
    the exact ``M``; any other failed step hands over to the trust region, which stops on the same
    tests (scipy's ``xtol``, ``ftol``).

    Raises:
        SolverError: the solver did not converge.
        noise_scale: ``ŝ`` when ``prior`` was divided by it (:func:`solve_linear`).
    """
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = residual_and_jacobian(x)
        return cache[key]

    def weighted_residual(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        value = -(residual(x) if residual is not None and key not in cache else evaluate(x)[0]) / sigma
        return value if prior is None else np.concatenate([value, x / prior])

    def weighted_jacobian(x: np.ndarray) -> np.ndarray:
        value = evaluate(x)[1] / sigma[:, None]
        return value if prior is None else np.vstack([value, np.diag(1.0 / prior)])

    x, evaluations, converged = np.array(start, dtype=float), 1, False
    f = weighted_residual(x)
    exact = approximate is None
    if exact:
        jacobian = weighted_jacobian(x)
    else:  # the first step with the linear fit's M: no M evaluated at the start
        jacobian = approximate / sigma[:, None] if prior is None else np.vstack([approximate / sigma[:, None], np.diag(1.0 / prior)])
    cost = float(f @ f)
    while True:  # Gauss-Newton from the linear solution
        step = tall_lstsq(jacobian * scale, -f) * scale
        predicted = float(np.sum((jacobian @ step) ** 2))  # |f|^2 - |f + J δ|^2 for the least-squares δ
        if np.linalg.norm(step) < XTOL * (XTOL + np.linalg.norm(x)) or predicted <= FTOL * cost:
            if not exact:  # only the exact M can tell that x is the solution
                jacobian, exact = weighted_jacobian(x), True
                continue
            converged = True
            break
        if evaluations >= max_iterations:
            break
        trial = x + step
        evaluate(trial)  # readings and M at once: from the linear solution, a step is nearly always taken
        f_trial = weighted_residual(trial)
        evaluations += 1
        cost_trial = float(f_trial @ f_trial)
        if not cost_trial <= cost:  # NaN too
            if not exact:  # the chord step failed: Gauss-Newton goes on from x with the exact M
                jacobian, exact = weighted_jacobian(x), True
                continue
            break  # the trust region takes over from x
        x, f, decrease, cost = trial, f_trial, cost - cost_trial, cost_trial
        jacobian = weighted_jacobian(x)
        if exact and decrease <= FTOL * (cost + decrease):
            converged = True
            break
        exact = True
    del jacobian, f
    if not converged:
        if evaluations >= max_iterations:
            raise SolverError(f"nonlinear least squares did not converge: {max_iterations} evaluations of the model reached")
        from scipy.optimize import least_squares  # about 0.1 s of start-up: only a failed Gauss-Newton step needs it

        result = least_squares(
            weighted_residual, x, jac=weighted_jacobian, method="trf", x_scale=scale, xtol=XTOL, ftol=FTOL, gtol=1e-14,
            max_nfev=max_iterations - evaluations,
        )
        if result.status <= 0:
            raise SolverError(f"nonlinear least squares did not converge: {result.message}")
        x, evaluations = result.x, evaluations + int(result.nfev)
        del result  # its copy of the Jacobian: at 10^5 readings, memory the covariance needs
    residual, jacobian = evaluate(x)
    weighted = jacobian / sigma[:, None]
    cache.clear()
    del jacobian
    if prior is not None:
        covariance, variance = _posterior(weighted, residual / sigma, prior, noise_scale)
        return Estimate(x, covariance, residual, variance, evaluations)
    variance = _variance(residual / sigma, len(start))
    return Estimate(x, _covariance(weighted, variance), residual, variance, evaluations)
