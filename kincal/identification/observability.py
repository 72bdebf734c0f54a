"""Observability indices of an identification Jacobian (Sun & Hollerbach's list).

With ``s_1 >= ... >= s_L`` the singular values of the ``m x L`` identification Jacobian
(kincal uses the noise-weighted ``M`` of the kept parameters with columns scaled by their
tolerances, so every index is dimensionless):

- ``O1`` Borm-Menq: ``(s_1 s_2 ... s_L)^(1/L) / sqrt(m)``
- ``O2`` Driels-Pathre: ``s_L / s_1`` (the inverse condition number)
- ``O3`` Nahvi: ``s_L`` (the minimum singular value)
- ``O4`` Nahvi-Hollerbach (noise amplification): ``s_L^2 / s_1``
- ``O5`` Sun-Hollerbach (A-optimality): ``1 / (1/s_1 + ... + 1/s_L)``

Larger is better for all five.

The identification matrices are tall (readings x parameters, 10^5 x 40 and more): a
Householder QR first (:func:`triangle`) keeps their singular values, right singular vectors and
least-squares solutions (:func:`tall_lstsq`) and leaves a parameters x parameters problem.
:class:`ScaledJacobianFigures` gives a result that has that matrix (the identification, the
plan) its singular values, condition number and indices.
"""

from __future__ import annotations

import numpy as np


TALL = 2
"""A matrix with more than this many times as many rows as columns is reduced by a QR first."""


def triangle(matrix: np.ndarray) -> np.ndarray:
    """``R`` of ``matrix = Q R`` (Householder) when the matrix is tall (:data:`TALL`), else the matrix itself.

    ``Q`` has orthonormal columns, so ``R`` has the singular values and right singular vectors
    of ``matrix``, and the same lengths and angles between its columns.
    """
    return np.linalg.qr(matrix, mode="r") if matrix.shape[0] > TALL * matrix.shape[1] else matrix


def tall_lstsq(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``np.linalg.lstsq(matrix, rhs, rcond=None)[0]``, by a QR of ``[matrix | rhs]`` first when the matrix is tall.

    With ``[A | b] = Q [R z; 0 ρ]``, ``|A x - b|^2 = |R x - z|^2 + ρ^2``: the minimum-norm
    least-squares solution of ``R x = z`` is that of ``A x = b``.
    """
    n = matrix.shape[1]
    if matrix.shape[0] <= TALL * (n + (rhs.shape[1] if rhs.ndim == 2 else 1)):
        return np.linalg.lstsq(matrix, rhs, rcond=None)[0]
    r = np.linalg.qr(np.column_stack([matrix, rhs]), mode="r")
    return np.linalg.lstsq(r[:n, :n], r[:n, n:] if rhs.ndim == 2 else r[:n, n], rcond=None)[0]


def observability_indices(jacobian: np.ndarray) -> dict[str, float]:
    """``O1`` to ``O5`` of an ``m x L`` identification Jacobian (see the module docstring)."""
    m = jacobian.shape[0]
    s = np.linalg.svd(triangle(jacobian), compute_uv=False)
    if s.size == 0 or s[-1] <= 0.0:
        return {"O1": 0.0, "O2": 0.0, "O3": 0.0, "O4": 0.0, "O5": 0.0}
    return {
        "O1": float(np.exp(np.mean(np.log(s))) / np.sqrt(m)),
        "O2": float(s[-1] / s[0]),
        "O3": float(s[-1]),
        "O4": float(s[-1] ** 2 / s[0]),
        "O5": float(1.0 / np.sum(1.0 / s)),
    }


def condition_number(jacobian: np.ndarray) -> float:
    """``s_1 / s_L`` of a matrix (infinite when rank deficient)."""
    s = np.linalg.svd(triangle(jacobian), compute_uv=False)
    return float(s[0] / s[-1]) if s.size and s[-1] > 0 else float("inf")


class ScaledJacobianFigures:
    """The figures of merit of a result's ``scaled_jacobian`` (``W M_kept diag(tol_kept)``), for a class that defines it.

    Shared by the identification and the plan: the singular values, their ratio and the
    observability indices of the same matrix.
    """

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of ``scaled_jacobian``, largest first."""
        return np.linalg.svd(self.scaled_jacobian, compute_uv=False)

    @property
    def condition_number(self) -> float:
        """Condition number of ``scaled_jacobian`` (:func:`condition_number`)."""
        return condition_number(self.scaled_jacobian)

    @property
    def observability(self) -> dict[str, float]:
        """Observability indices O1 to O5 of ``scaled_jacobian`` (:func:`observability_indices`)."""
        return observability_indices(self.scaled_jacobian)
