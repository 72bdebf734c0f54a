"""The Monte Carlo section of ``report.html``: what the template ``montecarlo.html.j2`` shows, and its figure.

Drawn from a ``kincal-results`` document with ``command: montecarlo``
(:mod:`kincal.report.montecarlo_results`) alone, every number formatted in the unit a person
reads (:func:`kincal.report.html.display`). The figure has two panels: each kept ES's empirical
spread over its reported sigma (1 when the sigmas are right; the band is ±20 %), and, when the
compensation was evaluated, each strategy's validation RMS over the evaluated runs. matplotlib
is imported inside the function and draws on its own Agg canvas.
"""

from __future__ import annotations

import base64
import io
import math
import statistics
from typing import Any

from kincal.report.figures import length_unit
from kincal.report.html import _fmt, _number, display

RATIO_COLOUR = "#1f5fa8"
OFF_COLOUR = "#d62728"
BAND = 0.2
"""The ratios within ``1 ± BAND`` are drawn as agreeing (the issue's 20 %)."""


def montecarlo_context(document: dict[str, Any]) -> dict[str, Any] | None:
    """The partial's variables, or None for a document that is not a Monte Carlo's."""
    block = document.get("montecarlo")
    if not isinstance(block, dict):
        return None
    rows = []
    for entry in document.get("error_sources") or []:
        if not isinstance(entry, dict) or entry.get("status") != "kept":
            continue
        unit = str(entry.get("unit") or "")
        shown = {key: display(_number(entry.get(key)), unit)[0] for key in ("true", "mean", "bias", "empirical_sigma", "reported_sigma",
                                                                           "predicted_sigma", "tolerance")}
        ratio = _number(entry.get("sigma_ratio"))
        rows.append({
            "index": entry.get("index", ""), "name": entry.get("name", "?"), "source": entry.get("source", "–"),
            "unit": display(None, unit)[1], "true": "drawn" if entry.get("drawn") else _fmt(shown["true"]),
            **{key: _fmt(value, 4 if key in ("mean", "true") else 3) for key, value in shown.items() if key != "true"},
            "ratio": _fmt(ratio, 3), "off": ratio is not None and abs(ratio - 1.0) > BAND,
            "coverage": _fmt(entry.get("coverage_1sigma"), 3), "meaning": entry.get("meaning") or "",
        })
    compensation = block.get("compensation") if isinstance(block.get("compensation"), dict) else None
    figure = montecarlo_figure_png(document)
    return {
        "runs": document.get("runs"), "seed": document.get("seed"), "requested": block.get("runs_requested"),
        "used": block.get("runs_used"), "failed": block.get("failed") or 0, "failures": block.get("failures") or {},
        "interrupted": bool(block.get("interrupted")), "noise": _fmt(block.get("noise_factor"), 3),
        "setup_errors": bool(block.get("setup_errors")), "draw_errors": bool(block.get("draw_errors")),
        "solver": block.get("solver"), "executor": block.get("executor"), "workers": block.get("workers"),
        "speed": _fmt(block.get("runs_per_second"), 3), "residual_ratio": _fmt((block.get("residual_ratio") or {}).get("mean"), 3),
        "rows": rows, "off": sum(1 for row in rows if row["off"]), "band": f"{BAND:.0%}",
        "compensation": _compensation(compensation) if compensation else None,
        "figure": base64.b64encode(figure).decode("ascii") if figure is not None else None,
    }


def _compensation(block: dict[str, Any]) -> dict[str, Any]:
    strategies = [s for s in block.get("strategies") or [] if isinstance(s, dict)]
    largest = max((_number((s.get(k) or {}).get("max")) or 0.0 for s in strategies for k in ("validation_rms", "validation_max")), default=0.0)
    scale, unit = length_unit(largest)

    def triple(stats: Any) -> list[str]:
        stats = stats if isinstance(stats, dict) else {}
        return [_fmt(None if _number(stats.get(k)) is None else _number(stats.get(k)) * scale, 3) for k in ("median", "p95", "max")]

    rows = [{"label": s.get("label") or s.get("strategy", "?"), "rms": triple(s.get("validation_rms")), "max": triple(s.get("validation_max"))}
            for s in strategies]
    return {"runs": len(block.get("runs") or []), "skipped": block.get("skipped"), "rows": rows, "unit": unit,
            "worse": worse_than_none(strategies, scale, unit)}


def worse_than_none(strategies: list[dict[str, Any]], scale: float, unit: str) -> list[str]:
    """A sentence per strategy whose median validation RMS is above the nominal NC's (``none``), with why that can happen."""
    medians = {str(s.get("strategy")): _number((s.get("validation_rms") or {}).get("median")) for s in strategies}
    labels = {str(s.get("strategy")): str(s.get("label") or s.get("strategy")) for s in strategies}
    none = medians.get("none")
    why = {
        "A": "A sets the NC's own parameters to their identified values and leaves every error source outside the NC model as it is; "
             "correcting only part of the error can add to the rest at some poses",
        "B": "B fits the NC's parameters alone to the readings, so they also absorb what they can of the errors outside the NC model; "
             "away from the measured poses that fit can be worse than none",
    }
    out = []
    for key, median in medians.items():
        if key != "none" and none is not None and median is not None and median > none:
            out.append(f"{labels[key]} leaves more than the nominal NC (median RMS {median * scale:.3g} against {none * scale:.3g} {unit}): "
                       + why.get(key, "its correction does not fit these machines") + " (docs/compensation.md, the strategies).")
    return out


def montecarlo_figure_png(document: dict[str, Any]) -> bytes | None:
    """The figure of the module docstring as PNG bytes, or None when no kept ES has a ratio."""
    entries = [e for e in document.get("error_sources") or [] if isinstance(e, dict) and _number(e.get("sigma_ratio")) is not None]
    if not entries:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    block = document.get("montecarlo") or {}
    compensation = block.get("compensation") if isinstance(block.get("compensation"), dict) else {}
    strategies = [s for s in compensation.get("strategies") or [] if isinstance(s, dict) and (s.get("validation_rms") or {}).get("values")]
    panels = 2 if strategies else 1
    figure = Figure(figsize=(10.0, 3.6 + 0.12 * max(0, len(entries) - 20)), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    grid = figure.add_gridspec(1, panels, width_ratios=[2.2, 1.0][:panels])
    axis = figure.add_subplot(grid[0, 0])
    ratios = [float(e["sigma_ratio"]) for e in entries]
    colours = [RATIO_COLOUR if abs(r - 1.0) <= BAND else OFF_COLOUR for r in ratios]
    positions = range(len(entries))
    axis.axhspan(1.0 - BAND, 1.0 + BAND, color="#eaf4ea", zorder=0)
    axis.axhline(1.0, color="#888888", linewidth=0.8, zorder=1)
    axis.bar(positions, ratios, color=colours, zorder=2)
    axis.set_xticks(list(positions), [str(e.get("name", "?")) for e in entries], rotation=60, ha="right", fontsize=7.5)
    axis.set_ylabel("empirical spread / reported sigma")
    axis.set_ylim(0.0, max(1.6, max(ratios) * 1.1) if all(math.isfinite(r) for r in ratios) else 1.6)
    axis.set_title(f"{document.get('runs', '?')} runs: spread of each kept ES over its reported sigma (band ±{BAND:.0%})", fontsize=9.5)
    if strategies:
        right = figure.add_subplot(grid[0, 1])
        values = [[float(v) for v in s["validation_rms"]["values"]] for s in strategies]
        scale, unit = length_unit(max(max(v) for v in values))
        none = next((statistics.median(v) for s, v in zip(strategies, values) if s.get("strategy") == "none"), None)
        worse = [none is not None and s.get("strategy") != "none" and statistics.median(v) > none for s, v in zip(strategies, values)]
        names = [str(s.get("label", s.get("strategy"))) + ("\n(> none)" if w else "") for s, w in zip(strategies, worse)]
        right.boxplot([[v * scale for v in vs] for vs in values], tick_labels=names, widths=0.5, medianprops={"color": RATIO_COLOUR})
        right.tick_params(axis="x", labelrotation=30, labelsize=8)
        for label, bad in zip(right.get_xticklabels(), worse):
            if bad:
                label.set_color(OFF_COLOUR)  # worse than no compensation: said in words under the figure
        if none is not None:
            right.axhline(none * scale, color="0.6", linestyle=":", linewidth=0.8, label="median of none")
            right.legend(fontsize=7, loc="upper right", frameon=False)
        right.set_ylabel(f"validation RMS ({unit})")
        right.set_title(f"residual after compensation, {len(values[0])} runs", fontsize=9.5)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
