"""The ``compensation`` section of the ``results.json`` that ``kincal compensate --report`` writes, and its figures.

The section records the strategy the NC was given (its parameters, those corrected by the
extended inverse kinematics; per parameter it may write, the raw value, its sigma, the value
written and why: :mod:`kincal.compensation.shrinkage`), the validation RMS the identification
predicts (:mod:`kincal.compensation.expected_residual`) and, for a simulated experiment, what every strategy leaves on the
true machine (:func:`kincal.compensation.residual_error.compare_strategies`): the radial error
of the tool point on each circle, the tool position error on random validation poses and on the
user's trajectory. The report draws each circle's strategies with
:func:`kincal.report.plots.radial_error_figure`, from the section alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from kincal.compensation.expected_residual import ExpectedResidual
from kincal.compensation.residual_error import SetupResidual, StrategyResidual
from kincal.compensation.strategies import Compensation
from kincal.model.parameters import Parameter
from kincal.report.plots import Curve, radial_error_figure


def compensation_section(
    compensation: Compensation, parameters: Sequence[Parameter], residuals: Sequence[StrategyResidual] | None,
    predicted: ExpectedResidual | None = None,
) -> dict[str, Any]:
    """The ``compensation`` section (``docs/results-schema.md``), SI.

    Args:
        compensation: the strategy the commands were computed with.
        parameters: the machine's parameters.
        residuals: every strategy's residual on the true machine, or None (measured data).
        predicted: the strategy's predicted validation RMS, when computed.
    """
    given = [
        {"name": p.name, "index": p.index, "unit": p.unit, "value": float(compensation.nc_values[i] + compensation.extra_values[i]),
         "role": "extended" if i in compensation.extra else "nc"}
        for i, p in enumerate(parameters) if compensation.nc_values[i] != 0.0 or i in compensation.extra
    ]
    section: dict[str, Any] = {"strategy": compensation.strategy, "label": compensation.label, "parameters": given,
                               "shrinkage": _shrinkage(compensation, parameters),
                               "predicted_validation_rms": None if predicted is None else predicted.rms,
                               "predicted_validation_rms_sigma": None if predicted is None else predicted.sigma,
                               "residuals": None}
    if residuals is not None:
        section["residuals"] = [_strategy(result) for result in residuals]
    return section


def _strategy(result: StrategyResidual) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "strategy": result.compensation.strategy, "label": result.compensation.label,
        "circles": {label: {"angles": r.angles.tolist(), "radial": r.values[:, 0].tolist(), "peak_to_valley": r.peak_to_valley, "rms": r.rms}
                    for label, r in result.circles.items()},
        "validation_rms": result.validation_rms, "validation_max": result.validation_max,
        "predicted_validation_rms": None if result.predicted is None else result.predicted.rms,
        "predicted_validation_rms_sigma": None if result.predicted is None else result.predicted.sigma,
        "trajectory": None,
    }
    if result.targets is not None:
        entry["trajectory"] = {"position_rms": result.targets.position_rms, "position_max": result.targets.position_max,
                               "rotation_max": result.targets.rotation_max}
    return entry


def _shrinkage(compensation: Compensation, parameters: Sequence[Parameter]) -> dict[str, Any] | None:
    """How the written values were taken from the fit: per kept parameter the strategy may write, raw, sigma, written, why."""
    shrinkage = compensation.shrinkage
    if shrinkage is None:
        return None
    n = len(parameters)
    entries = [
        {"name": e.name, "index": parameters[e.column].index, "unit": parameters[e.column].unit, "raw": e.raw, "sigma": e.sigma,
         "written": float(compensation.nc_values[e.column] + compensation.extra_values[e.column]), "prior_sigma": e.prior_sigma,
         "role": "extended" if e.column in compensation.extra else "nc", "reason": e.reason}
        for e in shrinkage.entries if e.column < n and (parameters[e.column].nc or e.column in compensation.extra)
    ]
    return {"rule": shrinkage.rule, "sweeps": shrinkage.sweeps, "left_out": [e["name"] for e in entries if e["prior_sigma"] == 0.0],
            "parameters": entries}


def compensation_figures_png(section: dict[str, Any], machine: str, planes: dict[str, tuple[Any, Any]] | None = None) -> list[tuple[str, bytes]]:
    """Per circle, ``(label, PNG)`` of every strategy's radial error on the true machine; empty without residuals.

    ``planes``: each circle's in-plane axes ``(u, v)`` by label (``setups[].circle.u``, ``.v``), to
    label the polar axis with the machine axes.
    """
    strategies = [s for s in section.get("residuals") or [] if isinstance(s, dict)]
    if not strategies:
        return []
    labels = list(strategies[0].get("circles") or {})
    figures = []
    for label in labels:
        curves = []
        for strategy in strategies:
            circle = (strategy.get("circles") or {}).get(label)
            if not isinstance(circle, dict) or not circle.get("radial"):
                continue
            residual = SetupResidual(label, np.asarray(circle["angles"], dtype=float), np.asarray(circle["radial"], dtype=float)[:, None])
            curves.append(Curve(str(strategy.get("label", "?")), str(strategy.get("strategy", "")), residual))
        if curves:
            figures.append((label, radial_error_figure(curves, f"{machine}: radial error of the tool point on circle {label}, true machine",
                                                       (planes or {}).get(label))))
    return figures
