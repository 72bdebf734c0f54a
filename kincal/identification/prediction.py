"""Predicted positions at poses the calibration did not measure, with their standard deviation.

A user commands the calibrated machine to joint values ``a`` (or to a tool pose, reached by the
nominal inverse kinematics: the NC's command). The calibrated model predicts where the point
the instrument watched then is — the reading the instrument of a set-up given by postures
(motion capture, a laser tracker) would give — and how far to trust that from the identified
parameters' covariance:

    y_i = g(T(q_i(e), e), e_I)             the position read in the instrument frame (m)
    J_i = d y_i / d e_k                    (3 x k) at the identified e, over the k kept ES
    Σ_i = J_i C J_i^T                      the covariance of the prediction (3 x 3, m²)
    σ_i,x = sqrt(Σ_i[0, 0]), ...,  σ_i = sqrt(tr Σ_i)   per axis, and the RMS radius

with ``q_i(e)`` the real machine's configuration at the command (loops closed by Newton),
``C`` the covariance of the kept ES (:attr:`kincal.identification.least_squares.Estimate.covariance`:
the posterior one with ``prior: tolerance``; it carries the residual ratio ``s²``, so a misfit
of the model widens it) and ``J_i`` the rows of ``M`` of the set-up's instrument at the new
postures (the same function the fit used). The prediction is in the instrument frame because
that is what the readings pin: the machine's base frame is known only through the registration
(the ES that would move it relative to the instrument are pruned as correlated with the
instrument's own), so a tool position in the base frame carries an error the readings never
saw. ``σ_i`` is the model's uncertainty only; a new reading of the point differs from ``y_i``
by ``error_sigma`` per axis, which adds what the model does not explain (the residual ratio
``s`` times the noise, or the cross-validated error where that is larger:
:func:`kincal.identification.validation.prediction_variance`). ``σ_i`` is first order in the
error of the parameters (a test checks it against Monte Carlo draws from ``C``).

Units: SI (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from kincal.errors import ConfigError
from kincal.identification.measurement_model import MeasurementModel, SetupModel
from kincal.identification.pipeline import Identification, noise_of
from kincal.identification.validation import UnexplainedScale, prediction_variance


@dataclass(frozen=True)
class Prediction:
    """Predicted positions and their covariance.

    Attributes:
        setup: the set-up whose instrument reads them (``instrument/set-up``).
        configurations: (N, n_q) the calibrated machine's configurations at the commands.
        positions: (N, 3) the predicted positions, m.
        covariance: (N, 3, 3) their covariance ``J_i C J_i^T``, m².
        error_sigma: (N, 3) per axis, the standard deviation of a new reading's difference from the
            prediction: the parameters' part and what the model does not explain
            (:func:`kincal.identification.validation.prediction_variance`), m.
    """

    setup: str
    configurations: np.ndarray
    positions: np.ndarray
    covariance: np.ndarray
    error_sigma: np.ndarray

    @property
    def sigma(self) -> np.ndarray:
        """(N, 3) the standard deviation per axis, m."""
        return np.sqrt(np.clip(np.diagonal(self.covariance, axis1=1, axis2=2), 0.0, None))

    @property
    def radius(self) -> np.ndarray:
        """(N,) ``sqrt(tr Σ_i)``, the RMS radius of each position's uncertainty, m."""
        return np.sqrt(np.clip(np.trace(self.covariance, axis1=1, axis2=2), 0.0, None))

    @property
    def error_radius(self) -> np.ndarray:
        """(N,) the RMS distance expected between a new reading and the prediction, ``sqrt(Σ error_sigma²)``, m."""
        return np.sqrt(np.sum(self.error_sigma**2, axis=1))


def nominal_configurations(
    result: Identification, joints: np.ndarray | None = None, poses: np.ndarray | None = None, guess: np.ndarray | None = None,
) -> np.ndarray:
    """The nominal machine's configurations (N, n_q) for actuated joint values (N, n_a) or tool poses (N, 4, 4).

    Joint values: the nominal forward kinematics (passive joints of loops solved); tool poses: the
    nominal inverse kinematics, what the NC commands, from ``guess`` (N, n_q; default the home),
    which picks the branch of a serial arm (another branch reaches the same pose with other errors).

    Raises:
        ConfigError: neither or both given.
        PoseError: a pose outside the workspace, singular or unreachable (its sample is named).
    """
    if (joints is None) == (poses is None):
        raise ConfigError("give either joint values or tool poses to predict at")
    kinematics = result.kinematics
    if joints is not None:
        return kinematics.solve_forward(np.atleast_2d(np.asarray(joints, dtype=float)))
    return kinematics.solve_inverse(np.asarray(poses, dtype=float).reshape(-1, 4, 4), guess=guess)


def posture_setups(result: Identification) -> list[str]:
    """The labels (``instrument/set-up``) of the set-ups given by postures: those whose reading can be predicted."""
    return [entry.label for entry in result.experiment.setups if entry.postures is not None]


def predict(
    result: Identification, joints: np.ndarray | None = None, poses: np.ndarray | None = None, setup: str | None = None,
    guess: np.ndarray | None = None,
) -> Prediction:
    """The calibrated model's positions at joint values or tool poses, with their covariance (module docstring).

    Args:
        result: an identification.
        joints: (N, n_a) actuated joint values (m, rad), in the machine's ``actuated`` order; or
        poses: (N, 4, 4) commanded tool poses in the base frame (reached by the nominal inverse kinematics).
        setup: the set-up whose instrument reads them (``instrument/set-up``; default the first given by postures).
        guess: with ``poses``, the start (N, n_q) of the inverse kinematics (:func:`nominal_configurations`).

    Raises:
        ConfigError: no set-up given by postures, an unknown set-up, or not both/neither of joints and poses.
        PoseError: a pose the nominal or the calibrated machine cannot reach.
    """
    labels = posture_setups(result)
    if not labels:
        raise ConfigError("no set-up of the experiment is given by postures (motion capture, a tracker at joint values): "
                          "there is no reading to predict at joint values")
    setup = setup or labels[0]
    if setup not in labels:
        raise ConfigError(f"unknown set-up '{setup}'; set-ups given by postures: {', '.join(labels)}")
    commands = nominal_configurations(result, joints, poses, guess)
    values, kept = result.values(), result.pruning.kept
    model = prediction_model(result, labels.index(setup), commands)
    configurations = model.configurations(values)[0]
    readings, matrix = model.evaluate(values, [configurations], with_matrix=True)
    lengths = model.row_kind == "length"
    if int(lengths.sum()) != 3 * len(commands):
        raise ConfigError(f"set-up '{setup}' does not read a position (x, y, z) per sample")
    jacobian = matrix[lengths][:, kept].reshape(-1, 3, len(kept))
    covariance = np.einsum("nik,kl,njl->nij", jacobian, result.final.covariance, jacobian)
    noise = noise_of(model, readings)[lengths].reshape(-1, 3)
    unexplained = result.unexplained or UnexplainedScale(result.residual_ratio)
    error = np.sqrt(prediction_variance(np.diagonal(covariance, axis1=1, axis2=2), noise, unexplained))
    return Prediction(setup, configurations, readings[lengths].reshape(-1, 3), covariance, error)


def prediction_model(result: Identification, index: int, commands: np.ndarray) -> MeasurementModel:
    """The measurement model of the ``index``-th set-up given by postures (registered frames, own ES) at new commands."""
    entries = [k for k, entry in enumerate(result.experiment.setups) if entry.postures is not None]
    trained: SetupModel = result.model.setups[entries[index]]
    count = len(commands)
    # a posture set-up's sample carries no data of its own but a measured orientation (pose readings), which no position depends on
    setup = trained.instrument.subset(trained.setup, np.zeros(count, dtype=int))
    poses = result.kinematics.tool_pose(commands)
    return MeasurementModel(result.kinematics, [replace(trained, setup=setup, commands=commands, poses=poses)], result.model.parameters)

