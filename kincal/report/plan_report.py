"""The plan and design sections of ``report.html``: what the template ``planning.html.j2`` shows, and its figure.

Drawn from a ``kincal-results`` document with ``command`` ``plan`` or ``design``
(:mod:`kincal.report.plan_results`) alone, every number formatted in the unit a person reads
(:func:`kincal.report.html.display`). The figure is each kept ES's predicted sigma over its
tolerance on a log axis, with the design's beside the user's plan; matplotlib is imported inside
the function and draws on its own Agg canvas.
"""

from __future__ import annotations

import io
import math
from typing import Any

from kincal.report.html import _fmt, _number, display

PLAN_COLOUR = "#b0b0b0"
DESIGN_COLOUR = "#1f5fa8"
UNPINNED_COLOUR = "#d62728"


def is_planning(document: dict[str, Any]) -> bool:
    """Whether a document is a plan or a design (it has no readings)."""
    return isinstance(document.get("plan"), dict)


def planning_context(document: dict[str, Any]) -> dict[str, Any] | None:
    """The partial's variables, or None for a document that is not a plan or a design."""
    if not is_planning(document):
        return None
    plan = document["plan"]
    pinned_ratio = _number(plan.get("pinned_ratio")) or 1.0 / 3.0
    design = document.get("design") if isinstance(document.get("design"), dict) else None
    rows = []
    for entry in document.get("error_sources") or []:
        if not isinstance(entry, dict) or entry.get("status") != "kept":
            continue
        unit = str(entry.get("unit") or "")
        sigma, label = display(_number(entry.get("predicted_sigma")), unit)
        tolerance, _ = display(_number(entry.get("tolerance")), unit)
        mine, _ = display(_number(entry.get("plan_predicted_sigma")), unit)
        ratio = _number(entry.get("predicted_ratio"))
        rows.append({
            "index": entry.get("index", ""), "name": entry.get("name", "?"), "source": entry.get("source", "–"), "unit": label,
            "tolerance": _fmt(tolerance, 3), "sigma": _fmt(sigma, 3), "ratio": _fmt(ratio, 3),
            "pinned": ratio is not None and ratio < pinned_ratio, "meaning": entry.get("meaning") or "",
            "preferred": bool(entry.get("preferred")),
            "plan_sigma": _fmt(mine, 3) if mine is not None else (entry.get("plan_status") or "–"),
            "improvement": _fmt(sigma / mine, 3) if sigma is not None and mine else "–",
        })
    setups = [{"label": s.get("label", "?"), "instrument": s.get("instrument", "–"), "samples": s.get("samples", "–"),
               "readings": s.get("readings", "–"), "noise": _fmt(display(_number(s.get("noise_rms")), "m")[0], 3),
               "angle_noise": _fmt(_number(s.get("noise_angle_rms")) * 1e6, 3) if _number(s.get("noise_angle_rms")) is not None else None}
              for s in document.get("setups") or [] if isinstance(s, dict)]
    return {
        "angle_noise": any(row["angle_noise"] is not None for row in setups),
        "note": plan.get("note") or "", "pinned_ratio": _fmt(pinned_ratio, 2), "rows": rows, "setups": setups,
        "unpinned": sum(1 for row in rows if not row["pinned"]),
        "observability": {k: _fmt(v, 3) for k, v in (document.get("observability") or {}).items()},
        "condition_number": _fmt(document.get("condition_number"), 4),
        "design": _design(design) if design else None,
        "figure": _figure_base64(document),
    }


def setup_text(block: Any) -> str:
    """A chosen set-up as a person reads it: ``table ball (0, 0, -900) mm, radius 150 mm, plane YZ, 51 samples``.

    Positions (three numbers, m) and ``radius`` / ``length`` (m) in mm; other keys as written.
    """
    if not isinstance(block, dict):
        return ""
    parts = []
    for key, value in block.items():
        name = key.replace("_", " ")
        if isinstance(value, (list, tuple)) and len(value) == 3 and all(isinstance(v, (int, float)) for v in value):
            parts.append(f"{name} ({', '.join(f'{v * 1e3:g}' for v in value)}) mm")
        elif key in ("radius", "length", "travel") and isinstance(value, (int, float)):
            parts.append(f"{name} {value * 1e3:g} mm")
        elif key == "samples":
            parts.append(f"{value} samples")
        elif isinstance(value, (str, int, float, bool)):
            parts.append(f"{name} {value}")
    return ", ".join(parts)


def _design(design: dict[str, Any]) -> dict[str, Any]:
    candidates = design.get("candidates") or {}
    values = design.get("criterion_value") or {}
    budget = design.get("budget") or {}
    parts = [f"{budget['setups']} set-ups" if budget.get("setups") else "", f"{budget['readings']} readings" if budget.get("readings") else ""]
    return {
        "criterion": design.get("criterion"), "error_sources": list(design.get("error_sources") or []), "method": design.get("method"),
        "prior_scale": _fmt(design.get("prior_scale"), 3), "budget": " and ".join(p for p in parts if p) or "–",
        "generated": candidates.get("generated"), "usable": candidates.get("usable"), "skipped": candidates.get("skipped"),
        "reasons": list(candidates.get("skipped_reasons") or []),
        "chosen": [c.get("label", "?") for c in design.get("chosen") or [] if isinstance(c, dict)],
        "chosen_setups": [{"label": c.get("label", "?"), "readings": c.get("readings", ""), "setup": setup_text(c.get("setup"))}
                          for c in design.get("chosen") or [] if isinstance(c, dict)],
        "readings": sum(int(c.get("readings") or 0) for c in design.get("chosen") or [] if isinstance(c, dict)),
        "plan_value": _fmt(values.get("plan"), 6), "greedy_value": _fmt(values.get("greedy"), 6), "design_value": _fmt(values.get("design"), 6),
        "exchanges": design.get("exchanges"), "passes": design.get("passes"), "file": design.get("experiment_file"),
        "simulated": bool(design.get("simulated")),
        "plan_error": design.get("plan_error"),
    }


def _figure_base64(document: dict[str, Any]) -> str | None:
    import base64

    data = predicted_sigma_png(document)
    return base64.b64encode(data).decode("ascii") if data is not None else None


def predicted_sigma_png(document: dict[str, Any]) -> bytes | None:
    """Each kept ES's predicted sigma / tolerance, a horizontal bar on a log axis, as a PNG (None without kept ES).

    A design document draws the user's plan's ratio (grey) beside the design's (blue). The
    dashed line is the pinned threshold (``plan.pinned_ratio``: ±3σ within ±tolerance), the dotted
    one the tolerance itself; the bars that reach the dashed line (red) are the ES the plan will not pin.
    """
    entries = [e for e in document.get("error_sources") or [] if isinstance(e, dict) and _number(e.get("predicted_ratio")) is not None]
    if not entries:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    pinned = _number((document.get("plan") or {}).get("pinned_ratio")) or 1.0 / 3.0
    is_design = isinstance(document.get("design"), dict)
    ratios = [float(e["predicted_ratio"]) for e in entries]
    mine = [(_number(e.get("plan_predicted_sigma")) or math.nan) / float(e["tolerance"]) if is_design and _number(e.get("tolerance")) else math.nan
            for e in entries]
    paired = any(math.isfinite(m) for m in mine)  # the user's plan beside the design's
    height = 0.9 + 0.24 * len(entries) * (1.6 if paired else 1.0)
    figure = Figure(figsize=(8.6, height), dpi=100)
    FigureCanvasAgg(figure)
    axis = figure.add_subplot()
    positions = list(range(len(entries)))[::-1]
    bar = 0.38 if paired else 0.7
    if paired:
        shown = [(p + bar / 2, m) for p, m in zip(positions, mine) if math.isfinite(m)]
        axis.barh([p for p, _ in shown], [m for _, m in shown], height=bar, color=PLAN_COLOUR)
    offset = -bar / 2 if paired else 0.0
    axis.barh([p + offset for p in positions], ratios, height=bar, color=[UNPINNED_COLOUR if r >= pinned else DESIGN_COLOUR for r in ratios])
    axis.set_xscale("log")
    axis.axvline(pinned, color="k", linestyle="--", linewidth=0.9)
    axis.axvline(1.0, color="k", linestyle=":", linewidth=0.9)
    who = "design" if is_design else "plan"
    handles = [*([Patch(color=DESIGN_COLOUR, label=f"{who}: pinned")] if any(r < pinned for r in ratios) else []),
               *([Patch(color=UNPINNED_COLOUR, label=f"{who}: not pinned")] if any(r >= pinned for r in ratios) else []),
               *([Patch(color=PLAN_COLOUR, label="your plan")] if paired else []),
               Line2D([], [], color="k", linestyle="--", linewidth=0.9, label=f"pinned below {pinned:.2g}"),
               Line2D([], [], color="k", linestyle=":", linewidth=0.9, label="the tolerance")]
    axis.set_yticks(positions, [f"{e.get('index', '')} {e.get('name', '?')}" for e in entries], fontsize=8)
    axis.set_ylim(-0.7, len(entries) - 0.3)
    axis.set_xlabel("predicted sigma / tolerance (log scale)", fontsize=9)
    axis.tick_params(axis="x", labelsize=8)
    axis.grid(True, axis="x", which="major", alpha=0.3)
    axis.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0, frameon=False)
    figure.subplots_adjust(left=0.3, right=0.8, top=1 - 0.25 / height, bottom=0.55 / height)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
