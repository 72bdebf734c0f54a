"""The results of ``kincal plan`` and ``kincal design``: ``results.json`` documents and the terminal tables.

Both documents are ``kincal-results`` version 2 (``docs/results-schema.md``, section *plan and
design*), with ``command`` ``plan`` or ``design``. They hold no readings: every ES has its
``status`` and, when kept, its ``predicted_sigma`` (SI) and ``predicted_ratio`` (sigma /
tolerance); a design document adds the ``design`` section and, per ES, the user's plan's
``plan_predicted_sigma``. Tables a person reads are in µm, degrees, ppm (per unit of travel for
error-function coefficients).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kincal.planning.design import SHOWN_REASONS, Design
from kincal.planning.plan import NO_READINGS, PINNED_RATIO, Plan
from kincal.model.parameters import Parameter
from kincal.report.results import document_header, error_source_entries, finite
from kincal.report.units import parameter_display


def _singular_values(plan: Plan) -> dict[str, Any]:
    """Of ``W M diag(tol)``: every column and the kept ones, largest first (the identification's ``singular_values`` section)."""
    tolerances = plan.tolerances
    scaled = plan.matrix / plan.sigma[:, None] * tolerances
    return {"all": np.linalg.svd(scaled, compute_uv=False).tolist(), "kept": plan.singular_values.tolist(),
            "columns": int(scaled.shape[1]), "kept_columns": len(plan.pruning.kept)}


def _error_sources(plan: Plan) -> list[dict[str, Any]]:
    sigma, ratio = plan.predicted_sigma, plan.ratio
    return error_source_entries(
        plan.experiment, plan.pruning,
        lambda j, _: {"predicted_sigma": float(sigma[j]), "predicted_ratio": float(ratio[j]), "pinned": bool(ratio[j] < PINNED_RATIO)},
    )


def _setups(plan: Plan) -> list[dict[str, Any]]:
    """Per set-up: samples, readings and the RMS of its datasheet noise, of its length readings (m) and of its angle readings (rad)."""
    rows, start = [], 0
    kinds = plan.model.row_kind
    for entry, model in zip(plan.experiment.setups, plan.model.setups):
        noise, kind = plan.sigma[start : start + model.size], kinds[start : start + model.size]

        def rms(values: np.ndarray) -> float | None:
            return float(np.sqrt(np.mean(values**2))) if values.size else None

        rows.append({"label": entry.label, "instrument": model.instrument.name, "samples": model.setup.samples, "readings": model.size,
                     "noise_rms": rms(noise[kind == "length"]), "noise_angle_rms": rms(noise[kind == "angle"])})
        start += model.size
    return rows


def plan_document(plan: Plan, command: str = "plan") -> dict[str, Any]:
    """The ``results.json`` document of a plan (``docs/results-schema.md``).

    Args:
        plan: the plan.
        command: ``plan``, or ``design`` for the plan of a designed experiment.
    """
    experiment = plan.experiment
    interpolation = None
    if plan.interpolation_error is not None:
        error = plan.interpolation_error
        interpolation = {"max_abs": error.max_abs, "max_relative": error.max_relative, "control_poses": error.control_poses}
    kept = bool(plan.pruning.kept)
    document = {
        **document_header(command, experiment),
        "plan": {"noise": "datasheet", "residual_variance": 1.0, "pinned_ratio": PINNED_RATIO, "note": NO_READINGS},
        "measurement_count": int(plan.model.size),
        "sample_count": int(plan.model.sample_count),
        "eij": {"method": experiment.eij_method, "grid_nodes": plan.grid_nodes, "interpolation": experiment.interpolation if plan.grid_nodes else None,
                "interpolation_error": interpolation},
        "pruning": {"observability_ratio": plan.options.observability_ratio, "correlation_tolerance": plan.options.correlation_tolerance,
                    "scale_by_tolerance": plan.options.scale_by_tolerance, "kept_condition_number": plan.pruning.condition_number},
        "fit": {"parameters": plan.options.parameters},
        "kept": [experiment.parameters[j].name for j in plan.pruning.kept],
        "condition_number": plan.condition_number if kept else None,
        "observability": plan.observability if kept else {},
        "singular_values": _singular_values(plan),
        "setups": _setups(plan),
        "error_sources": _error_sources(plan),
        "warnings": plan_warnings(plan),
        "timings": plan.timings,
    }
    return finite(document)


def plan_warnings(plan: Plan, advice: str = "add set-ups that see them (kincal design chooses some)") -> list[str]:
    """One warning when kept ES are not pinned (predicted sigma at least :data:`PINNED_RATIO` of the tolerance), ending with ``advice``."""
    unpinned = plan.unpinned
    if not unpinned:
        return []
    parameters, ratio = plan.experiment.parameters, plan.ratio
    shown = ", ".join(f"{parameters[j].name} ({ratio[j]:.2f})" for j in unpinned[:8]) + (", ..." if len(unpinned) > 8 else "")
    return [f"this plan will not pin {len(unpinned)} of the {len(plan.pruning.kept)} kept error sources (predicted sigma / tolerance "
            f">= {PINNED_RATIO:.2g}): {shown}; {advice}"]


def design_document(design: Design, experiment_file: str | None) -> dict[str, Any]:
    """The ``results.json`` document of a design: the designed experiment's plan and the ``design`` section.

    Args:
        design: the design.
        experiment_file: the designed experiment's file name as written beside it, or None.
    """
    document = plan_document(design.designed, "design")
    spec = design.problem.spec
    document["experiment"] = str(spec.path)
    user = _user_sigmas(design)
    for entry in document["error_sources"]:
        entry["plan_predicted_sigma"], entry["plan_status"] = user.get(entry["name"], (None, None))
    selection = design.selection
    document["design"] = finite({
        "experiment_file": experiment_file,
        "simulated": "simulation" in design.document,
        "method": "greedy selection, then exchange passes (kincal.planning.selection)",
        "criterion": spec.criterion,
        "error_sources": design.designed_for_names,
        "prior_scale": spec.prior_scale,
        "budget": {"setups": spec.max_setups, "readings": spec.max_readings},
        "candidates": {"generated": design.generated, "usable": len(design.candidates), "skipped": len(design.skipped),
                       "skipped_reasons": design.skipped[:SHOWN_REASONS]},
        "identifiable": [design.base[j].name for j in design.pruning.kept],
        "chosen": [{"label": c.label, "readings": int(size), "setup": {k: v for k, v in c.block.items() if k != "label"}}
                   for c, size in zip(design.chosen, _chosen_readings(design))],
        "criterion_value": {"plan": design.plan_value, "design": selection.value, "greedy": selection.greedy_value},
        "exchanges": selection.exchanges,
        "passes": selection.passes,
        "plan_error": design.user_plan_error,
    })
    document["warnings"] = ([f"the experiment's own set-ups could not be planned: {design.user_plan_error}"] if design.user_plan_error else []) + \
        (_skipped_warning(design) if design.skipped else []) + \
        plan_warnings(design.designed, "candidates that see them, a larger budget or another instrument would")
    document["timings"] = design.timings
    return document


def _chosen_readings(design: Design) -> list[int]:
    return [int(design.readings[c]) for c in design.selection.chosen]


def _skipped_warning(design: Design) -> list[str]:
    return [f"{len(design.skipped)} of the {design.generated} candidate set-ups were skipped (they leave the workspace, meet a singular "
            f"pose or cannot be reached); the first: {design.skipped[0]}"]


def _user_sigmas(design: Design) -> dict[str, tuple[float | None, str]]:
    """Per ES name of the user's plan: its predicted sigma (None unless kept) and status."""
    plan = design.user_plan
    if plan is None:
        return {}
    statuses = {step.parameter: step.status for step in plan.pruning.steps}
    sigma = plan.predicted_sigma
    return {p.name: (None if j in statuses else float(sigma[j]), statuses.get(j, "kept")) for j, p in enumerate(plan.experiment.parameters)}


# ----------------------------------------------------------------------------------- terminal tables


def _shown(value: float | None, parameter: Parameter) -> str:
    if value is None or not math.isfinite(value):
        return "–"
    scale, _ = parameter_display(parameter)
    return f"{value * scale:.4g}"


def pruning_lines(plan: Plan) -> list[str]:
    """The unobservable, correlated (with what they merge into), excluded and kept ES, as ``kincal run`` prints them."""
    parameters, steps = plan.experiment.parameters, plan.pruning.steps
    unobservable = [parameters[s.parameter].index for s in steps if s.status == "unobservable"]
    lines = [f"not observable (< {plan.options.observability_ratio:g} of the largest coefficient of M): {', '.join(map(str, unobservable)) or 'none'}",
             "correlated, merged into kept ones:"]
    for step in steps:
        if step.status == "correlated":
            lines.append(f"  {parameters[step.parameter].index:>3} {parameters[step.parameter].name:<22} ~ "
                         + ", ".join(f"{parameters[k].name} ({c:+.3g})" for k, c in step.merged_into.items()))
    excluded = [s for s in steps if s.status == "excluded"]
    if excluded:
        lines.append(f"excluded (not in the '{plan.options.parameters}' parameter set): {len(excluded)} error sources")
    lines.append(f"kept ({len(plan.pruning.kept)}): {', '.join(str(parameters[j].index) for j in plan.pruning.kept)}")
    return lines


def plan_text(plan: Plan) -> str:
    """The plan as text: set-ups and their noise, pruning, the predicted sigma of every kept ES, singular values, O1-O5."""
    experiment = plan.experiment
    parameters = experiment.parameters
    lines = [f"{experiment.machine.name}: plan of {len(experiment.setups)} set-ups, {plan.model.size} readings, {len(parameters)} error sources "
             f"({len(experiment.machine.parameters)} machine + {len(experiment.instrument_parameters)} instrument)",
             NO_READINGS, "", "set-ups (datasheet noise at the nominal readings, RMS):"]
    for row in _setups(plan):
        noise = [f"{row['noise_rms'] * 1e6:.3g} µm" if row["noise_rms"] is not None else "",
                 f"{row['noise_angle_rms'] * 1e6:.3g} µrad" if row["noise_angle_rms"] is not None else ""]
        lines.append(f"  {row['label']:<24} {row['instrument']:<22} {row['samples']:>5} samples {row['readings']:>6} readings  "
                     f"noise {', '.join(n for n in noise if n)}")
    if plan.interpolation_error is not None:
        error = plan.interpolation_error
        lines.append(f"EIJ: {experiment.interpolation} interpolation on {plan.grid_nodes} nodes; error on {error.control_poses} "
                     f"control poses {error.max_relative:.2e} of the largest coefficient")
    else:
        lines.append("EIJ: exact (automatic differentiation at every measurement pose)")
    lines += pruning_lines(plan)
    lines += ["", *_sigma_table(parameters, plan.pruning.kept, plan.predicted_sigma, plan.ratio)]
    lines.append(f"  pinned: predicted sigma < {PINNED_RATIO:.2g} of the tolerance (±3 sigma within ±tolerance)")
    lines += ["", *plan_summary_lines(plan)]
    return "\n".join(lines)


def plan_summary_lines(plan: Plan) -> list[str]:
    """The singular values, condition number and O1-O5 of ``W M_kept diag(tol)``."""
    values = plan.singular_values
    shown = " ".join(f"{v:.3g}" for v in values) if len(values) <= 12 else \
        " ".join(f"{v:.3g}" for v in values[:6]) + " ... " + " ".join(f"{v:.3g}" for v in values[-6:])
    return [f"singular values of W M diag(tolerance) of the kept ES (noise sigmas per tolerance): {shown}",
            f"condition number {plan.condition_number:.4g}; " + " ".join(f"{k}={v:.3g}" for k, v in plan.observability.items())]


def _sigma_table(parameters: list[Parameter], kept: list[int], sigma: np.ndarray, ratio: np.ndarray,
                 user: dict[str, tuple[float | None, str]] | None = None) -> list[str]:
    """Per kept ES: tolerance, predicted sigma, sigma / tolerance, pinned; with ``user``, the user's plan's sigma and the ratio."""
    header = f"  {'ES':>3}  {'name':<22} {'unit':<8} {'tolerance':>10} {'predicted σ':>12} {'σ/tol':>7}  pinned"
    if user is not None:
        header += f" {'your plan σ':>12} {'design/plan':>11}"
    lines = [header, "  " + "-" * (len(header) - 2)]
    for j in kept:
        p = parameters[j]
        _, unit = parameter_display(p)
        line = (f"  {p.index:>3}  {p.name:<22} {unit:<8} {_shown(p.tolerance, p):>10} {_shown(float(sigma[j]), p):>12} "
                f"{ratio[j]:>7.3f}  {'yes' if ratio[j] < PINNED_RATIO else 'NO':>6}")
        if user is not None:
            mine, status = user.get(p.name, (None, None))
            line += f" {_shown(mine, p) if mine is not None else (status or '–'):>12} " + (f"{sigma[j] / mine:>11.3f}" if mine else f"{'':>11}")
        lines.append(line)
    return lines


def design_text(design: Design) -> str:
    """The design as text: candidates and skips, the chosen set-ups, the criterion, each ES's sigma against the user's plan."""
    spec, selection, plan = design.problem.spec, design.selection, design.designed
    budget = " and ".join(part for part in (f"{spec.max_setups} set-ups" if spec.max_setups else "",
                                            f"{spec.max_readings} readings" if spec.max_readings else "") if part)
    about = ", ".join(design.designed_for_names) if spec.error_sources else f"every identifiable ES ({len(design.designed_for)})"
    lines = [f"{plan.experiment.machine.name}: design of at most {budget} from {design.generated} candidate set-ups "
             f"({len(design.candidates)} usable, {len(design.skipped)} skipped)"]
    for reason in design.skipped[:SHOWN_REASONS]:
        lines.append(f"  skipped {reason}")
    if len(design.skipped) > SHOWN_REASONS:
        lines.append(f"  ... and {len(design.skipped) - SHOWN_REASONS} more")
    lines.append(f"criterion {spec.criterion} on {about}, prior {spec.prior_scale:g} x tolerance; greedy selection then "
                 f"{selection.passes} exchange passes ({selection.exchanges} swaps)")
    lines.append(f"criterion (lower is better): your plan {_criterion(design.plan_value)}, greedy {selection.greedy_value:.6g}, "
                 f"design {selection.value:.6g}")
    lines.append(f"chosen ({len(selection.chosen)} set-ups, {int(sum(_chosen_readings(design)))} readings): "
                 + ", ".join(c.label for c in design.chosen))
    if design.user_plan_error:
        lines.append(f"your own set-ups could not be planned: {design.user_plan_error}")
    lines += ["", NO_READINGS, *pruning_lines(plan), ""]
    lines += _sigma_table(plan.experiment.parameters, plan.pruning.kept, plan.predicted_sigma, plan.ratio, _user_sigmas(design))
    lines += ["", *plan_summary_lines(plan)]
    return "\n".join(lines)


def _criterion(value: float | None) -> str:
    return "–" if value is None else f"{value:.6g}"
