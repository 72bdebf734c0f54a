"""The results of a Monte Carlo: its ``results.json`` document (``command: montecarlo``) and its terminal table.

The document is a ``kincal-results`` version 2 document (``docs/results-schema.md``, section
*montecarlo*): the run count and seed at the top, the settings and the compensation's spread
under ``montecarlo``, and per ES ``mean``, ``bias``, ``empirical_sigma``, ``reported_sigma``,
``sigma_ratio``, ``coverage_1sigma`` and ``predicted_sigma`` (SI; null for an ES the pruning
removed, or when too few runs finished). Tables a person reads are in µm and degrees.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kincal.compensation.residual_spread import ResidualSpread, summary
from kincal.planning.montecarlo import MonteCarlo
from kincal.report.results import document_header, finite, pruning_fields
from kincal.report.units import parameter_display

FAILURES_SHOWN = 5
"""Failed runs whose message the document and the table show."""


def _error_sources(mc: MonteCarlo) -> list[dict[str, Any]]:
    experiment = mc.model.experiment
    parameters = experiment.parameters
    steps = {step.parameter: step for step in mc.pruning.steps}
    position = {j: i for i, j in enumerate(mc.kept)}
    statistics = {
        "mean": mc.mean, "bias": mc.bias, "empirical_sigma": mc.empirical_sigma, "reported_sigma": mc.reported_sigma,
        "sigma_ratio": mc.sigma_ratio, "coverage_1sigma": mc.coverage_1sigma, "predicted_sigma": mc.predicted_sigma,
    }
    entries = []
    for j, p in enumerate(parameters):
        step = steps.get(j)
        drawn = bool(mc.model.drawn[j])
        entry: dict[str, Any] = {
            "name": p.name, "index": p.index, "source": p.source, "unit": p.unit, "tolerance": p.tolerance,
            "status": "kept" if step is None else step.status, "drawn": drawn, "true": None if drawn else float(mc.model.fixed[j]),
            "meaning": p.meaning,
        }
        for key, values in statistics.items():
            entry[key] = float(values[position[j]]) if j in position else None
        if step is not None:
            entry.update(pruning_fields(step, parameters))
        entries.append(entry)
    return entries


def _distribution(values: np.ndarray) -> dict[str, Any]:
    return {"values": [float(v) for v in values], **summary(values)}


def _compensation(spread: ResidualSpread | None) -> dict[str, Any] | None:
    if spread is None:
        return None
    return {
        "runs": spread.runs, "skipped": spread.skipped,
        "strategies": [{
            "strategy": s.strategy, "label": s.label, "validation_rms": _distribution(s.validation_rms),
            "validation_max": _distribution(s.validation_max), "circles": {k: _distribution(v) for k, v in s.circles.items()},
        } for s in spread.strategies],
    }


def montecarlo_document(mc: MonteCarlo, spread: ResidualSpread | None = None) -> dict[str, Any]:
    """The ``results.json`` document of a Monte Carlo (``docs/results-schema.md``).

    Args:
        mc: the Monte Carlo.
        spread: the residual after compensation over some of its runs, or None.
    """
    experiment = mc.model.experiment
    options = mc.options
    base = mc.base
    document = {
        **document_header("montecarlo", experiment),
        "simulated": True,
        "runs": len(mc.runs),
        "seed": options.seed,
        "measurement_count": int(base.observed.size),
        "sample_count": int(base.model.sample_count),
        "eij": {"method": experiment.eij_method, "grid_nodes": base.grid_nodes, "interpolation": experiment.interpolation if base.grid_nodes else None},
        "pruning": {"observability_ratio": experiment.fit.observability_ratio, "correlation_tolerance": experiment.fit.correlation_tolerance,
                    "scale_by_tolerance": experiment.fit.scale_by_tolerance, "kept_condition_number": mc.pruning.condition_number},
        "fit": {"parameters": experiment.fit.parameters, "solver": options.solver},
        "kept": [experiment.parameters[j].name for j in mc.kept],
        "montecarlo": {
            "runs_requested": options.runs, "runs_used": mc.count, "failed": len(mc.failures),
            "failures": {str(run): message for run, message in sorted(mc.failures.items())[:FAILURES_SHOWN]},
            "interrupted": mc.interrupted, "noise_factor": options.noise, "setup_errors": options.setup_errors,
            "draw_errors": options.draw_errors, "solver": options.solver, "executor": mc.executor, "workers": mc.workers,
            "runs_per_second": mc.runs_per_second,
            "residual_ratio": {"mean": float(np.nanmean(mc.residual_ratio)) if mc.count else None,
                               "median": float(np.nanmedian(mc.residual_ratio)) if mc.count else None},
            "compensation": _compensation(spread),
        },
        "error_sources": _error_sources(mc),
        "warnings": list(mc.warnings),
        "timings": mc.timings,
    }
    return finite(document)


def _show(value: float, scale: float) -> str:
    return f"{value * scale:.4g}" if np.isfinite(value) else "–"


def format_montecarlo(mc: MonteCarlo, spread: ResidualSpread | None = None) -> str:
    """The Monte Carlo as text: the settings, per kept ES its statistics, then the residual after each strategy."""
    experiment = mc.model.experiment
    parameters = experiment.parameters
    options = mc.options
    draws = [name for name, on in (("set-up errors (instrument ES)", options.setup_errors), ("machine ES", options.draw_errors)) if on]
    lines = [
        f"{experiment.machine.name}: Monte Carlo of {len(mc.runs)} runs"
        + (f" (interrupted: {len(mc.runs)} of {options.runs} finished)" if mc.interrupted else "")
        + f", seed {options.seed}; {mc.base.observed.size} readings per run, noise {options.noise:g} x datasheet"
        + (f", {' and '.join(draws)} drawn uniformly within their tolerances" if draws else ", nothing drawn but the noise"),
        f"identification per run: {'the whole fit of the experiment (nonlinear)' if options.nonlinear else 'weighted linear least squares on M at the nominal machine'}; "
        f"{len(mc.kept)} of {len(parameters)} ES kept by the shared pruning",
        "",
        f"  {'ES':>3}  {'name':<24} {'unit':<7} {'true':>10} {'mean':>10} {'bias':>10} {'spread':>10} {'reported':>10} {'ratio':>6} "
        f"{'cover':>6} {'predicted':>10}",
    ]
    lines.append("  " + "-" * (len(lines[-1]) - 2))
    mean, bias, empirical, reported = mc.mean, mc.bias, mc.empirical_sigma, mc.reported_sigma  # each a pass over every run
    coverage, predicted = mc.coverage_1sigma, mc.predicted_sigma
    for i, j in enumerate(mc.kept):
        p = parameters[j]
        scale, unit = parameter_display(p)
        true = "drawn" if mc.model.drawn[j] else _show(mc.model.fixed[j], scale)
        lines.append(
            f"  {p.index:>3}  {p.name:<24} {unit:<7} {true:>10} {_show(mean[i], scale):>10} {_show(bias[i], scale):>10} "
            f"{_show(empirical[i], scale):>10} {_show(reported[i], scale):>10} {empirical[i] / reported[i]:>6.3f} "
            f"{coverage[i]:>6.3f} {_show(predicted[i], scale):>10}"
        )
    lines.append("  spread: std of (estimate - true) over the runs; reported: mean of the runs' sigmas; ratio = spread / reported; "
                 "cover: fraction within ±1 reported sigma (0.683 expected); predicted: noise only, linearised at the nominal machine")
    if mc.failures:
        shown = "; ".join(f"run {run}: {message}" for run, message in sorted(mc.failures.items())[:FAILURES_SHOWN])
        lines.append(f"  {len(mc.failures)} runs failed and are left out: {shown}")
    if spread is not None:
        lines.append("")
        if spread.skipped:
            lines.append(f"residual after compensation: not evaluated ({spread.skipped})")
        else:
            lines.append(f"residual after compensation, on the true machines of {len(spread.runs)} runs (a subsample), tool position "
                         "error on the validation poses (µm): median / 95th percentile / max over the runs")
            for s in spread.strategies:
                rms, largest = summary(s.validation_rms), summary(s.validation_max)
                lines.append(f"  {s.label:<24} RMS {rms['median'] * 1e6:8.3f} / {rms['p95'] * 1e6:8.3f} / {rms['max'] * 1e6:8.3f}   "
                             f"max {largest['median'] * 1e6:8.3f} / {largest['p95'] * 1e6:8.3f} / {largest['max'] * 1e6:8.3f}")
    lines.append("")
    lines.append(f"{len(mc.runs)} runs in {mc.timings['runs']:.3g} s ({mc.runs_per_second:.4g} runs/s on {mc.workers} "
                 f"{'worker' if mc.workers == 1 else 'workers'}, {mc.executor}); set-up {mc.timings['setup']:.3g} s"
                 + (f"; residual after compensation {mc.timings['compensation']:.3g} s ({len(spread.runs)} runs, each a full comparison "
                    "of the strategies)" if spread is not None and "compensation" in mc.timings else ""))
    return "\n".join(lines)
