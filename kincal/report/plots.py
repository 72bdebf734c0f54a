"""Plots of the residual radial error on a circle, as the paper's figures 7 and 10.

One figure, two panels, one curve per strategy:

- **polar**: the radial error ``m(θ)`` (µm) drawn about a reference circle: the plot radius is
  ``m(θ)``, with the centre of the plot at ``-2 · max|m|``, so the dashed circle in the middle
  is zero error, outside is a bar longer than its nominal length;
- **unrolled**: ``m`` against ``θ`` (degrees).

The legend gives each curve's peak-to-valley and RMS. matplotlib's Agg backend (no display);
the PNG is written atomically (a temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kincal.compensation.residual_error import SetupResidual, StrategyResidual
from kincal.errors import CompensationError
from kincal.files.output_files import write_output

STYLES = {  # colour, line style, width: "none" broad and pale so that a curve on top of it stays visible
    "none": ("0.55", "-", 4.0),
    "A": ("tab:red", "--", 1.6),
    "B": ("tab:blue", "-.", 1.6),
    "C": ("tab:green", "-", 1.6),
}


@dataclass(frozen=True)
class Curve:
    """One curve of the figure.

    Attributes:
        label: the legend's label (``A``, ``C (back_torsion)``).
        strategy: ``none``, ``A``, ``B`` or ``C`` (picks the colour and line style).
        residual: the angles (rad) and radial errors (m).
    """

    label: str
    strategy: str
    residual: SetupResidual


def curves_for(results: Sequence[StrategyResidual], circle: str) -> list[Curve]:
    """The curves of one circle (an ``instrument/setup`` label of :attr:`StrategyResidual.circles`).

    Raises:
        CompensationError: no such circle (the circles are listed).
    """
    curves = []
    for result in results:
        if circle not in result.circles:
            raise CompensationError(f"unknown circle '{circle}'; available: {', '.join(result.circles) or '(none)'}")
        curves.append(Curve(result.compensation.label, result.compensation.strategy, result.circles[circle]))
    return curves


def radial_error_figure(curves: Sequence[Curve], title: str = "", plane: tuple[Sequence[float], Sequence[float]] | None = None) -> bytes:
    """The figure as PNG bytes (see the module docstring).

    Args:
        curves: one per strategy.
        title: the figure's title.
        plane: the circle's in-plane axes ``(u, v)`` (base frame; ``θ = 0`` along ``u``): the polar
            axis is then labelled with the machine axes (``+X``, ``+Y``, ``-X``, ``-Y``) as the
            identification's circle plots are, and the unrolled one ``θ from +X towards +Y``.
    """
    from kincal.report.circle_figures import axis_name
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not curves:
        raise CompensationError("nothing to plot: no curves")
    figure = Figure(figsize=(12.0, 5.2), dpi=110)
    FigureCanvasAgg(figure)  # the Agg backend, without touching pyplot's global state
    polar = figure.add_subplot(1, 2, 1, projection="polar")
    flat = figure.add_subplot(1, 2, 2)
    largest = max(float(np.abs(c.residual.values[:, 0]).max()) for c in curves) * 1e6
    largest = largest if largest > 0.0 else 1.0
    for curve in curves:
        theta = np.asarray(curve.residual.angles, dtype=float)
        error = curve.residual.values[:, 0] * 1e6
        colour, style, width = STYLES.get(curve.strategy, ("k", "-", 1.6))
        label = f"{curve.label}: p-v {curve.residual.peak_to_valley * 1e6:.2f} µm, rms {curve.residual.rms * 1e6:.2f} µm"
        closed_theta, closed_error = np.append(theta, theta[0] + 2 * np.pi), np.append(error, error[0])
        polar.plot(closed_theta, closed_error, style, color=colour, linewidth=width, label=label)
        flat.plot(np.degrees(theta), error, style, color=colour, linewidth=width, label=label)
    ring = np.linspace(0.0, 2.0 * np.pi, 361)
    polar.plot(ring, np.zeros_like(ring), ":", color="k", linewidth=0.7)
    polar.set_rorigin(-2.0 * largest)
    polar.set_ylim(-1.05 * largest, 1.05 * largest)
    polar.set_yticks([-largest, 0.0, largest], [f"{-largest:.3g}", "0", f"{largest:.3g}"], fontsize=8)
    polar.set_rlabel_position(67.5)
    polar.set_title("radial error (µm); dotted: zero", fontsize=10)
    towards = ""
    if plane is not None:
        u, v = (np.asarray(axis, dtype=float) for axis in plane)
        names = [axis_name(u), axis_name(v), axis_name(-u), axis_name(-v)]
        polar.set_thetagrids([0, 90, 180, 270], names, fontsize=9, fontweight="bold")
        towards = f", from {names[0]} towards {names[1]}"
    flat.axhline(0.0, color="k", linestyle=":", linewidth=0.7)
    flat.set_xlabel(f"θ (deg){towards}")
    flat.set_ylabel("radial error (µm)")
    flat.set_xlim(0.0, 360.0)
    flat.set_xticks(np.arange(0, 361, 45))
    flat.grid(True, linewidth=0.4)
    flat.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)  # under the axes, off every curve
    flat.set_title("unrolled", fontsize=10)
    if title:
        figure.suptitle(title, fontsize=11)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def write_radial_error_plot(path: Path, curves: Sequence[Curve], title: str = "") -> Path:
    """Write :func:`radial_error_figure` to ``path`` (PNG) atomically; returns the path.

    Raises:
        CompensationError: the folder does not exist, or ``path`` is not a ``.png``.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise CompensationError("the plot is a PNG: give a file name ending in .png", str(path))
    write_output(path, radial_error_figure(curves, title), error=CompensationError)
    return path
