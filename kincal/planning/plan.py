"""Planning a calibration before anything is measured: how precisely will these set-ups pin each ES?

No reading is measured and none is simulated. For the set-ups of an experiment, the pipeline's
own pieces give, at the nominal machine (``e = 0``):

- the commanded poses and NC commands of every set-up (:func:`kincal.identification.pipeline.build_setups`);
  a set-up given by measured ``postures`` comes with its readings and is registered on them
  first (:func:`kincal.identification.pipeline.register`), as the fit does, so that the plan is
  linearised about the registered instrument frame;
- ``M`` from the experiment's EIJ method, exact or the grid (:func:`kincal.identification.pipeline.eij_source`);
- the 1-sigma noise ``σ_i`` of every reading: its instrument's datasheet figure at the nominal
  readings (:func:`kincal.identification.pipeline.noise_of`);
- the fit's pruning of ``W M`` (``W = diag(1/σ)``), so the kept, unobservable and correlated
  ES are the ones an identification of these set-ups would report.

The predicted covariance of the kept ES is the linearised one at the nominal machine, with the
residual variance ``s^2 = 1`` (the noise is the datasheet's):

    J = W M_kept,    C = (J^T J)^-1,    σ̂_j = sqrt(C_jj)

which is what ``kincal run --noise datasheet`` reports to first order (it scales ``C`` by the
``s^2`` of its readings). With the fit's ``prior: tolerance`` (each kept ES a zero-mean prior of
standard deviation ``p_j = prior_scale · tol_j``) it is the posterior covariance,
``C = P (P J^T J P + I)^-1 P`` with ``P = diag(p)``. With ``parameters: auto`` the plan is that of
the full geometry: what the fit keeps when it has at least
:data:`~kincal.identification.validation.AUTO_READINGS_PER_PARAMETER` readings per kept ES
(with fewer it may choose a smaller model by cross-validation, which needs readings). An ES is **pinned** when ``σ̂_j`` is below :data:`PINNED_RATIO` of its
tolerance, so that its ±3σ interval lies inside ±tolerance; a kept ES that is not pinned is one
this plan identifies only roughly. The singular values, the condition number and the observability
indices O1-O5 are those of the tolerance-scaled ``J diag(tol)`` (dimensionless: noise per tolerance),
as in an identification.

Units: SI (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from kincal.errors import IdentifiabilityError
from kincal.identification.eij_grid import InterpolationError
from kincal.identification.experiment import Experiment
from kincal.identification.fit import _prune, candidate_columns
from kincal.identification.least_squares import _covariance
from kincal.identification.measurement_model import MeasurementModel
from kincal.identification.observability import ScaledJacobianFigures
from kincal.identification.options import FitOptions
from kincal.identification.pipeline import build_setups, eij_source, noise_of, pruning_hints, register
from kincal.identification.pruning import PruningResult
from kincal.identification.stopwatch import Stopwatch
from kincal.model.kinematics import Kinematics

PINNED_RATIO = 1.0 / 3.0
"""An ES is pinned when its predicted sigma is below this fraction of its tolerance (±3σ within ±tolerance)."""
NO_READINGS = (
    "no readings were measured or simulated: each predicted sigma is the linearised covariance (J^T J)^-1 at the nominal "
    "machine, J = W M of the kept ES, W = 1/(each instrument's datasheet noise), s^2 = 1"
)
"""What a plan is, in one sentence for the user."""


@dataclass
class Plan(ScaledJacobianFigures):
    """The predicted precision of an experiment's set-ups (see the module docstring).

    Attributes:
        experiment: the experiment whose set-ups are planned.
        kinematics: the machine's kinematics.
        model: the measurement model of the set-ups (nominal, unregistered).
        nominal: the nominal machine's readings (n,), SI.
        sigma: the datasheet 1-sigma noise of each reading at the nominal readings (n,), SI.
        matrix: ``M`` at the nominal machine (n x n_parameters), from the experiment's EIJ method.
        pruning: the fit's pruning of ``W M`` (every parameter not kept has a step with its reason).
        options: the fit options the pruning used.
        covariance: ``(J^T J)^-1`` of the kept ES, in the order of ``pruning.kept`` (SI^2).
        interpolation_error: the grid EIJ's error on control poses, or None for the exact EIJ.
        grid_nodes: nodes of the EIJ grid (0 for exact).
        timings: seconds per phase (``graph``, ``noise``, ``eij``, ``pruning``, ``covariance``).
    """

    experiment: Experiment
    kinematics: Kinematics
    model: MeasurementModel
    nominal: np.ndarray
    sigma: np.ndarray
    matrix: np.ndarray
    pruning: PruningResult
    options: FitOptions
    covariance: np.ndarray
    interpolation_error: InterpolationError | None
    grid_nodes: int
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def kept_sigma(self) -> np.ndarray:
        """``σ̂`` of each kept ES, in the order of ``pruning.kept`` (SI)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def predicted_sigma(self) -> np.ndarray:
        """``σ̂`` of every parameter (n_parameters,), SI; NaN where the ES is not kept."""
        sigma = np.full(len(self.experiment.parameters), np.nan)
        sigma[self.pruning.kept] = self.kept_sigma
        return sigma

    @property
    def tolerances(self) -> np.ndarray:
        """The tolerance of every parameter (n_parameters,), SI."""
        return np.array([p.tolerance for p in self.experiment.parameters])

    @property
    def ratio(self) -> np.ndarray:
        """``σ̂ / tolerance`` of every parameter; NaN where the ES is not kept."""
        return self.predicted_sigma / self.tolerances

    @property
    def unpinned(self) -> list[int]:
        """The kept ES whose ``σ̂`` is at least :data:`PINNED_RATIO` of their tolerance, worst first."""
        ratio = self.ratio
        return sorted((j for j in self.pruning.kept if ratio[j] >= PINNED_RATIO), key=lambda j: -ratio[j])

    @property
    def scaled_jacobian(self) -> np.ndarray:
        """``W M_kept diag(tol_kept)``: dimensionless, in units of noise per tolerance."""
        kept = self.pruning.kept
        return self.matrix[:, kept] / self.sigma[:, None] * self.tolerances[kept]



def plan(experiment: Experiment, kinematics: Kinematics | None = None) -> Plan:
    """Predict, without readings, how precisely the experiment's set-ups identify every ES.

    Args:
        experiment: the experiment (its ``simulation`` block and measurement files, if any, are
            not used).
        kinematics: reuse an existing kinematics of the experiment's machine.

    Returns:
        The plan: kept, unobservable and correlated ES, and the predicted sigma of every kept ES.

    Raises:
        PoseError: a set-up leaves the workspace or meets a singular pose (the set-up is named).
        IdentifiabilityError: nothing observable, a preferred ES unobservable, fewer readings than
            kept ES.
    """
    stopwatch = Stopwatch()
    kinematics = kinematics or Kinematics(experiment.machine)
    parameters = experiment.parameters
    setups = build_setups(experiment, kinematics)
    measured = [i for i, entry in enumerate(experiment.setups) if entry.readings is not None]
    if measured:  # postures come with their readings: linearise about the registered instrument frames, as the fit does
        registered = register([setups[i] for i in measured], np.concatenate([experiment.setups[i].readings.reshape(-1) for i in measured]))
        for i, model_setup in zip(measured, registered):
            setups[i] = model_setup
    model = MeasurementModel(kinematics, setups, parameters)
    stopwatch.lap("graph")
    source, interpolation_error = eij_source(experiment, kinematics)
    nominal, matrix = model.evaluate(np.zeros(len(parameters)), [s.commands for s in setups], source, with_matrix=True)
    sigma = noise_of(model, nominal)
    stopwatch.lap("eij")
    options = planned_options(experiment.fit)
    pruning = _prune(matrix, sigma, model, candidate_columns(model, options.parameters), options, pruning_hints(experiment, kinematics),
                     f"not in the '{options.parameters}' parameter set")
    stopwatch.lap("pruning")
    prior = None
    if options.prior == "tolerance":
        prior = options.prior_scale * np.array([parameters[j].tolerance for j in pruning.kept])
    covariance = predicted_covariance(matrix[:, pruning.kept], sigma, prior)
    stopwatch.lap("covariance")
    return Plan(experiment, kinematics, model, nominal, sigma, matrix, pruning, options, covariance, interpolation_error,
                source.node_count if source is not None else 0, stopwatch.timings)


def planned_options(options: FitOptions) -> FitOptions:
    """The fit options a plan uses: ``parameters: auto`` is the full geometry (see the module docstring)."""
    return replace(options, parameters="full") if options.parameters == "auto" else options


def predicted_covariance(matrix: np.ndarray, sigma: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
    """The covariance of a least-squares estimate with ``s^2 = 1``: ``(J^T J)^-1``, ``J = W M``, ``W = diag(1/σ)``.

    With ``prior`` (the standard deviations ``p`` of a zero-mean prior on each column), the
    posterior covariance ``P (P J^T J P + I)^-1 P``, ``P = diag(p)``.

    Args:
        matrix: ``M`` of the estimated columns (n x k), SI.
        sigma: the 1-sigma noise of each reading (n,), SI.
        prior: the prior's standard deviation of each column (k,), SI, or None.

    Raises:
        IdentifiabilityError: fewer readings than columns, a zero column, or rank deficiency (without a prior).
    """
    weighted = matrix / sigma[:, None]
    if prior is not None:
        scaled = weighted * prior
        return prior[:, None] * np.linalg.inv(scaled.T @ scaled + np.eye(len(prior))) * prior[None, :]
    if matrix.shape[0] <= matrix.shape[1]:
        raise IdentifiabilityError(f"{matrix.shape[0]} planned readings cannot identify {matrix.shape[1]} error sources; add set-ups or samples")
    return _covariance(weighted, 1.0)
