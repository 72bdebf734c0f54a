"""The residual a compensation is expected to leave, predicted from the identification alone.

No true machine is needed: the prediction is what the posterior of the identified parameters
(:mod:`kincal.compensation.shrinkage`: ``e ~ N(m, P)`` over the kept columns) says the tool
position error will be on the validation targets when the NC is given ``ẽ`` (its nc values,
plus strategy C's extra values, which the extended inverse kinematics removes to first order).
Linearised at the nominal configurations ``q_i`` of the ``N`` targets, with ``G_i`` the
position rows of the EIJ there (the columns kept by the identification or written by the
compensation; every other ES is taken as zero):

    r_i = G_i (e - ẽ),          RMS² = (1/N) Σ_i |r_i|²

    E[RMS²] = (1/N) Σ_i |G_i (m - ẽ)|² + tr(Q P),          Q = (1/N) Σ_i G_iᵀ G_i

and, ``r`` being Gaussian under the posterior, ``Var[RMS²] = 2 tr((Q P)²) + 4 μᵀ P μ`` with
``μ = (1/N) Σ_i G_iᵀ G_i (m - ẽ)``. Reported: ``rms = sqrt(E[RMS²])`` and its sigma
``sqrt(Var[RMS²]) / (2 rms)``. The sigma is the posterior's: it does not count the
uncertainty of the prior itself (an ES left out is taken as zero) nor the second-order terms
(C's linearisation, a fraction of a µm on the paper's machine).

Units: SI (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kincal.compensation.shrinkage import Shrinkage, shrink
from kincal.compensation.strategies import Compensation
from kincal.compensation.trajectory_files import Targets
from kincal.errors import CompensationError
from kincal.identification.pipeline import Identification
from kincal.model.kinematics import Kinematics


@dataclass(frozen=True)
class ExpectedResidual:
    """The predicted RMS tool position error on the validation targets (m).

    Attributes:
        rms: ``sqrt(E[RMS²])``.
        sigma: its posterior standard deviation.
        systematic: ``sqrt((1/N) Σ |G_i (m - ẽ)|²)``, the part the posterior mean predicts.
        spread: ``sqrt(tr(Q P))``, the part the posterior covariance adds.
    """

    rms: float
    sigma: float
    systematic: float
    spread: float


def validation_eij(kinematics: Kinematics, targets: Targets) -> np.ndarray:
    """The position rows of the EIJ (N, 3, n_e) at the nominal configurations of the targets (m per unit of each ES)."""
    q = targets.guess
    if q is None:
        q = kinematics.solve_inverse(targets.poses, np.zeros(kinematics.n_e), check_workspace=False)
    return kinematics.sensitivity(q).eij[:, :3, :]


def expected_residual(posterior: Shrinkage, compensation: Compensation, eij: np.ndarray) -> ExpectedResidual:
    """The predicted validation RMS of ``compensation`` under ``posterior`` (module docstring).

    Args:
        posterior: the full identification's posterior (its kept columns; instrument ES are ignored).
        compensation: what the NC is given.
        eij: :func:`validation_eij`, (N, 3, n_e).
    """
    n_e = eij.shape[2]
    written = compensation.nc_values + compensation.extra_values
    kept = [k for k, j in enumerate(posterior.kept) if j < n_e]
    columns = sorted({posterior.kept[k] for k in kept} | {int(j) for j in np.flatnonzero(written)})
    where = {j: c for c, j in enumerate(columns)}
    mean = np.zeros(len(columns))
    covariance = np.zeros((len(columns), len(columns)))
    rows = [where[posterior.kept[k]] for k in kept]
    mean[rows] = posterior.mean[kept]
    covariance[np.ix_(rows, rows)] = posterior.posterior_covariance[np.ix_(kept, kept)]
    g = eij[:, :, columns]
    q = np.einsum("nri,nrj->ij", g, g) / len(g)
    difference = mean - written[columns]
    systematic = float(difference @ q @ difference)
    qp = q @ covariance
    spread = float(np.trace(qp))
    mu = q @ difference
    variance = 2.0 * float(np.sum(qp * qp.T)) + 4.0 * float(mu @ covariance @ mu)
    rms = float(np.sqrt(max(systematic + spread, 0.0)))
    sigma = float(np.sqrt(max(variance, 0.0)) / (2.0 * rms)) if rms > 0.0 else 0.0
    return ExpectedResidual(rms, sigma, float(np.sqrt(max(systematic, 0.0))), float(np.sqrt(max(spread, 0.0))))


def predict(identification: Identification, compensation: Compensation, targets: Targets,
            posterior: Shrinkage | None = None, eij: np.ndarray | None = None) -> ExpectedResidual:
    """:func:`expected_residual` on ``targets`` with the identification's posterior (default :func:`kincal.compensation.shrinkage.shrink`)."""
    posterior = posterior or shrink(identification)
    eij = validation_eij(identification.kinematics, targets) if eij is None else eij
    return expected_residual(posterior, compensation, eij)


def refuse_worse_than_none(compensation: Compensation, predicted: ExpectedResidual, none: ExpectedResidual, hint: str = "") -> None:
    """Raise when the compensation is predicted to leave more than no compensation on the validation targets.

    Raises:
        CompensationError: ``predicted.rms > none.rms``; the message gives both figures (µm).
    """
    if compensation.strategy != "none" and predicted.rms > none.rms:
        raise CompensationError(
            f"strategy {compensation.label} is predicted worse than no compensation on the validation poses "
            f"({predicted.rms * 1e6:.3g} ± {predicted.sigma * 1e6:.2g} µm RMS against {none.rms * 1e6:.3g} µm for none)"
            + (f"; {hint}" if hint else "")
        )
