"""The radial-error plot of a circle, as ball-bar vendors draw it, from a ``setups[]`` entry of ``results.json``.

Two panels for one circle (``setups[].circle``):

- **polar**: as ball-bar software draws it, the path's radial deviation from the measured
  path's least-squares circle (:mod:`kincal.report.iso230_4`: centring removed, so the plot
  shows what ISO 230-4 calls the circular deviation), ``d(θ) = |p(θ) - c| - R`` with
  ``p(θ) = (L + m(θ)) (cos θ, sin θ)``; the prediction is drawn about the same circle. It is
  magnified about a reference circle: the plot radius is ``d(θ) - r_0`` with ``r_0`` below the
  smallest deviation, so the dashed circle is zero and outside it the path is outside the
  least-squares circle. The angular axis is labelled with the machine axes of the circle's
  plane (``+X`` at ``θ = 0`` for an ``XY`` circle, ``+Y`` at 90°), each ring of the grid is one
  division of the stated scale (``2 µm/div``) and carries its value, an arrow shows the direction
  of travel; the circular deviation G, the centre offset and (both directions) the hysteresis H
  of ISO 230-4 are written under it;
- **unrolled**: the readings as the bar gives them, ``m`` against ``θ`` (degrees; the
  centring included), with the residual ``measured - predicted``.

Measured readings are open markers, the calibrated model's prediction a line; with both
directions of travel, the counter-clockwise run is blue circles and a solid line, the clockwise
run orange crosses and a dashed line, so that one run drawn over the other leaves both visible.
The legends sit outside the plotting areas, never over a curve.
matplotlib is imported when a figure is made (Agg canvas, no pyplot).
"""

from __future__ import annotations

import io
import math
from typing import Any

import numpy as np

from kincal.report.figures import length_unit
from kincal.report.iso230_4 import DIRECTION_NAMES, covers_full_circle, least_squares_circle, path_points

RUN_COLOURS = {1: "#1f5fa8", -1: "#d9720b"}
RUN_MARKERS = {1: ("o", "none", 3.4), -1: ("x", None, 3.6)}
"""Marker, face colour (None: the run's colour) and size of each run: a cross shows through an open circle."""
PREDICTED_COLOUR = "#222222"
RESIDUAL_COLOUR = "#2ca02c"
AXIS_NAMES = "XYZ"


def axis_name(vector: Any) -> str:
    """A direction of the base frame as a machine axis, ``+X`` or ``-Z``; any other as its components ``(0.71, 0.71, 0)``."""
    direction = np.asarray(vector, dtype=float)
    axis = int(np.argmax(np.abs(direction)))
    if abs(abs(direction[axis]) - 1.0) < 1e-9:
        return f"{'+' if direction[axis] > 0 else '-'}{AXIS_NAMES[axis]}"
    return "(" + ", ".join(f"{v:.2g}" for v in direction) + ")"


def plane_name(u: Any, v: Any) -> str:
    """``XY plane`` for a circle in a plane of two machine axes, else ``plane normal (a, b, c)``."""
    first, second = axis_name(u), axis_name(v)
    if first.startswith("+") and second.startswith("+") and len(first) == len(second) == 2:
        return f"{first[1]}{second[1]} plane"
    return f"plane normal {axis_name(np.cross(np.asarray(u, dtype=float), np.asarray(v, dtype=float)))}"


def division(span: float, divisions: int = 4) -> float:
    """The smallest of 1, 2, 5 · 10^k that cuts ``span`` into at most ``divisions`` steps (1 for a zero span)."""
    if not span > 0:
        return 1.0
    raw = span / divisions
    power = 10.0 ** math.floor(math.log10(raw))
    return next(step * power for step in (1.0, 2.0, 5.0, 10.0) if step * power >= raw * (1 - 1e-12))


def _runs(circle: dict[str, Any]) -> list[tuple[int, np.ndarray]]:
    directions = np.asarray(circle.get("directions") or [1] * len(circle["angles"]), dtype=int)
    return [(sign, np.flatnonzero(directions == sign)) for sign in (1, -1) if np.any(directions == sign)]


def _closed(theta: np.ndarray, values: np.ndarray, full: bool) -> tuple[np.ndarray, np.ndarray]:
    """The run's points in order of angle, the first repeated at the end on a full circle."""
    key = np.mod(theta, 2 * math.pi) if full else theta
    order = np.argsort(key)
    theta, values = key[order], values[order]
    if full:
        theta, values = np.append(theta, theta[0] + 2 * math.pi), np.append(values, values[0])
    return theta, values


def _arrays(circle: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(angles, measured, predicted)`` of a ``circle`` object, or None when it is missing or ragged."""
    if not isinstance(circle, dict):
        return None
    try:
        arrays = [np.asarray(circle[key], dtype=float) for key in ("angles", "measured", "predicted")]
    except (KeyError, TypeError, ValueError):
        return None
    if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1 or len(arrays[0]) < 3 or not all(np.isfinite(a).all() for a in arrays):
        return None
    return arrays[0], arrays[1], arrays[2]


def iso_text(iso: Any, names: list[str], scale: float, unit: str) -> str:
    """``G 49.2 µm · centre offset +X -0.0, +Y -69.1 µm · H 1.46 µm``: the ISO 230-4 figures of ``setups[].iso230_4`` for the plot
    (in the plot's unit; the centre offset along the plane's first two axes ``names``), or empty."""
    if not isinstance(iso, dict):
        return ""
    parts = []
    deviation = iso.get("circular_deviation")
    if isinstance(deviation, (int, float)):
        parts.append(f"G {deviation * scale:.3g} {unit}")
    offset = iso.get("centre_offset")
    if isinstance(offset, (list, tuple)) and len(offset) == 2 and all(isinstance(v, (int, float)) for v in offset):
        largest = max(abs(offset[0]), abs(offset[1])) * scale
        decimals = max(0, 2 - math.floor(math.log10(largest))) if largest > 0 else 0  # three digits of the larger
        x, y = (round(v * scale, decimals) + 0.0 for v in offset)  # + 0.0: no "-0.0"
        parts.append(f"centre offset {names[0]} {x:+.{decimals}f}, {names[1]} {y:+.{decimals}f} {unit}")
    hysteresis = iso.get("hysteresis")
    if isinstance(hysteresis, (int, float)):
        parts.append(f"H {hysteresis * scale:.3g} {unit}")
    return "ISO 230-4: " + " · ".join(parts) if parts else ""


def radial_figure_png(setup: dict[str, Any]) -> bytes | None:
    """The polar and unrolled radial-error plot of one circle (the module docstring), as a PNG.

    Args:
        setup: a ``setups[]`` entry with a ``circle`` object (``angles``, ``directions``,
            ``measured``, ``predicted``, ``u``, ``v``, ``radius``) and optionally ``iso230_4``.

    Returns:
        The PNG's bytes, or None without a usable ``circle``.
    """
    arrays = _arrays(setup.get("circle"))
    if arrays is None:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    circle = setup["circle"]
    angles, measured, predicted = arrays
    nominal = float(circle.get("radius") or 1.0)
    fitted = least_squares_circle(path_points(angles, measured, nominal))
    about = {"measured": fitted.deviations,
             "predicted": np.linalg.norm(path_points(angles, predicted, nominal) - fitted.centre, axis=1) - fitted.radius}
    scale, unit = length_unit(float(np.max(np.abs(np.concatenate([measured, predicted, *about.values()])))))
    measured, predicted = measured * scale, predicted * scale
    about = {key: value * scale for key, value in about.items()}
    values = np.concatenate([*about.values(), [0.0]])
    step = division(float(np.ptp(values)))
    low, high = math.floor(values.min() / step) * step, math.ceil(values.max() / step) * step
    high = max(high, low + step)
    runs = _runs(circle)
    both = len(runs) > 1

    figure = Figure(figsize=(10.6, 5.6), dpi=100)
    FigureCanvasAgg(figure)
    polar = figure.add_subplot(1, 2, 1, projection="polar")
    flat = figure.add_subplot(1, 2, 2)
    for sign, members in runs:
        full = covers_full_circle(angles[members])
        name = f" {DIRECTION_NAMES[sign]}" if both else ""
        colour = RUN_COLOURS[sign]
        marker, face, size = RUN_MARKERS[sign]
        face = colour if face is None else face
        line = "-" if sign > 0 else "--"
        theta, shown = _closed(angles[members], about["measured"][members], full)
        _, model = _closed(angles[members], about["predicted"][members], full)
        polar.plot(theta, shown, marker=marker, linestyle="-", color=colour, markersize=size, markerfacecolor=face, linewidth=0.7,
                   label=f"measured{name}")
        polar.plot(theta, model, color=PREDICTED_COLOUR if not both else colour, linewidth=1.1, linestyle=line,
                   label=f"predicted{name}", alpha=0.85)
        theta, shown = _closed(angles[members], measured[members], full)
        _, model = _closed(angles[members], predicted[members], full)
        degrees = np.degrees(theta)
        flat.plot(degrees, shown, marker, color=colour, markersize=size, markerfacecolor=face, label=f"measured{name}")
        flat.plot(degrees, model, line, color=PREDICTED_COLOUR if not both else colour, linewidth=1.1, label=f"predicted{name}")
        flat.plot(degrees, shown - model, ":", color=RESIDUAL_COLOUR if not both else colour, linewidth=1.2, label=f"measured − predicted{name}")

    ring = np.linspace(0.0, 2 * math.pi, 361)
    polar.plot(ring, np.zeros_like(ring), "--", color="0.45", linewidth=0.8, label="0: the least-squares circle")
    polar.set_rorigin(low - 1.4 * (high - low))
    polar.set_ylim(low, high)
    rings = np.arange(low, high + step / 2, step)
    polar.set_yticks(rings)
    for label in polar.set_yticklabels([f"{value:+g}" if value else "0" for value in rings], fontsize=7, color="0.25"):
        label.set_bbox({"facecolor": "white", "edgecolor": "none", "alpha": 0.75, "pad": 0.6})
    polar.set_rlabel_position(112.5)  # between the axes' labels, clear of the arrows at 30-60° and 210-240°
    u, v = circle.get("u", (1, 0, 0)), circle.get("v", (0, 1, 0))
    names = [axis_name(u), axis_name(v), axis_name(-np.asarray(u, dtype=float)), axis_name(-np.asarray(v, dtype=float))]
    polar.set_thetagrids([0, 90, 180, 270], names, fontsize=9, fontweight="bold")
    polar.grid(True, linewidth=0.5, alpha=0.6)
    polar.set_title(f"about the least-squares circle; {step:g} {unit}/div", fontsize=9, pad=16)
    for sign, _ in runs:  # the direction of travel, an arrow outside the plot at 45° (cw: at 225°)
        start = math.radians(30 if sign > 0 else 240)
        end = start + sign * math.radians(30)
        polar.annotate("", xy=(end, high + 0.35 * (high - low)), xytext=(start, high + 0.35 * (high - low)), annotation_clip=False,
                       arrowprops={"arrowstyle": "-|>", "color": RUN_COLOURS[sign], "linewidth": 1.4,
                                   "connectionstyle": f"arc3,rad={0.25 * sign}"})
        polar.text((start + end) / 2, high + 0.62 * (high - low), DIRECTION_NAMES[sign], color=RUN_COLOURS[sign], fontsize=8,
                   ha="center", va="center")
    polar.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(-0.5, 1.16), frameon=False)
    figures = iso_text(setup.get("iso230_4"), names, scale, unit)
    if figures:
        polar.text(0.5, -0.13, figures, transform=polar.transAxes, ha="center", va="top", fontsize=8)

    flat.axhline(0.0, color="0.45", linestyle="--", linewidth=0.8)
    flat.set_xlabel(f"θ (deg), from {names[0]} towards {names[1]}", fontsize=9)
    flat.set_ylabel(f"bar reading: radial deviation ({unit})", fontsize=9)
    flat.set_title("as read (table ball as the centre)", fontsize=9)
    if all(covers_full_circle(angles[m]) for _, m in runs):
        flat.set_xlim(0.0, 360.0)
        flat.set_xticks(np.arange(0, 361, 45))
    flat.tick_params(labelsize=8)
    flat.grid(True, linewidth=0.4, alpha=0.6)
    flat.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2 if both else 3, frameon=False)  # under the axes, off every curve
    radius = setup["circle"].get("radius")
    title = f"{setup.get('label', '?')}: {plane_name(u, v)}"
    if isinstance(radius, (int, float)):
        title += f", radius {radius * 1e3:g} mm"
    figure.suptitle(title, fontsize=11)
    figure.subplots_adjust(left=0.15, right=0.98, top=0.82, bottom=0.3 if both else 0.2, wspace=0.32)  # fixed: no tight_layout pass
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
