"""The figures of the HTML report, drawn from a ``results.json`` document (schema ``kincal-results`` 2).

matplotlib is imported inside each function and draws on a :class:`matplotlib.figure.Figure`
with its own Agg canvas: no pyplot, no global backend, so importing kincal stays fast and a
caller's matplotlib set-up is left alone.
"""

from __future__ import annotations

import io
import math
from typing import Any

from kincal.report.headline import BEYOND_TOLERANCE, NOT_SIGNIFICANT, entry_flags
from kincal.report.units import length_unit

BEFORE_COLOUR = "#b0b0b0"
AFTER_COLOUR = "#1f5fa8"
REJECTED_COLOUR = "#d62728"
BOUNDARY_COLOUR = "#888888"


def _length(value: Any) -> float:
    """``value`` as a float (m), NaN when it is missing or not a number."""
    try:
        result = float(value)
    except (TypeError, ValueError):
        return math.nan
    return result


def _tick_step(count: int, most: int = 30) -> int:
    """The smallest of 1, 2, 5, 10, 20, 50, ... that puts at most ``most`` ticks on ``count`` samples."""
    step = 1
    while count / step > most:
        step = step * 5 // 2 if str(step)[0] == "2" else step * 2
    return step


def _log_axis(before: list[float], after: list[float]) -> tuple[bool, float]:
    """Whether the y axis is logarithmic, and the floor for values at or below zero there.

    Logarithmic when the calibrated residuals are so much smaller than the registration's
    (90 % of them below 1/30 of the largest *before*) that a linear axis would flatten them.
    """
    positive = [v for v in before + after if math.isfinite(v) and v > 0]
    top = max((v for v in before if math.isfinite(v)), default=0.0)
    finite_after = sorted(v for v in after if math.isfinite(v))
    if not positive or top <= 0 or not finite_after:
        return False, 0.0
    p90 = finite_after[min(len(finite_after) - 1, int(0.9 * len(finite_after)))]
    if p90 >= top / 30:
        return False, 0.0
    return True, min(positive) / 2


def _turn_crowded_labels(figure: Any, axis: Any) -> None:
    """Turn the set-up labels (the major x tick labels) when they overlap, and heighten the figure to keep the plot's size.

    The smallest of 30, 60 and 90 degrees at which parallel neighbours clear each other is taken:
    labels whose centres are ``d`` apart clear at angle ``a`` when ``d · sin(a)`` exceeds the text height.
    """
    renderer = figure.canvas.get_renderer()
    texts = [text for text in axis.get_xticklabels() if text.get_text()]
    boxes = sorted((text.get_window_extent(renderer) for text in texts), key=lambda box: box.x0)
    if not any(left.x1 + 4 > right.x0 for left, right in zip(boxes, boxes[1:])):
        return
    flat_height = max(box.height for box in boxes)
    spacing = min(right.x0 + right.width / 2 - left.x0 - left.width / 2 for left, right in zip(boxes, boxes[1:]))
    rotation = next((a for a in (30, 60) if spacing * math.sin(math.radians(a)) > 1.35 * flat_height), 90)
    axis.tick_params(axis="x", which="major", labelrotation=rotation)
    for text in texts:
        text.set(ha="right", rotation_mode="anchor")
    turned_height = max(text.get_window_extent(renderer).height for text in texts)
    width, height = figure.get_size_inches()
    figure.set_size_inches(width, height + (turned_height - flat_height) / figure.dpi)
    figure.tight_layout()


def setup_groups(samples: list[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    """The samples grouped by their ``setup`` label, the set-ups in order of first appearance.

    Args:
        samples: the document's ``samples`` entries.

    Returns:
        ``[(label, [sample, ...]), ...]``; a sample without a set-up label goes into ``"?"``.
    """
    groups: dict[str, list[dict[str, Any]]] = {}
    for sample in samples:
        groups.setdefault(str(sample.get("setup") or "?"), []).append(sample)
    return list(groups.items())


def residual_figure_png(document: dict) -> bytes | None:
    """The per-sample residuals before and after calibration, as a PNG.

    One marker series per model: *before* is the nominal machine with only the instruments' own
    error sources fitted (the registration), *after* the calibrated model; each value is the norm
    of the length components of a sample's residual. Samples are grouped by set-up, in the order
    of the document, with a vertical line between set-ups and each set-up's label under its
    samples. Rejected samples (robust loss) are circled in red on their *after* value. The y axis
    is in µm while the largest value is below 1 mm, else in mm.

    Args:
        document: a ``kincal-results`` document (version 2); only ``samples`` is read.

    Returns:
        The PNG's bytes, or None when the document has no samples.
    """
    samples = [s for s in document.get("samples") or [] if isinstance(s, dict)]
    if not samples:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    groups = setup_groups(samples)
    ordered = [sample for _, members in groups for sample in members]
    before = [_length(s.get("before")) for s in ordered]
    after = [_length(s.get("after")) for s in ordered]
    finite = [abs(v) for v in before + after if math.isfinite(v)]
    scale, unit = length_unit(max(finite, default=0.0))
    before = [v * scale for v in before]
    after = [v * scale for v in after]
    logarithmic, floor = _log_axis(before, after)
    if logarithmic:
        before = [max(v, floor) if math.isfinite(v) else v for v in before]
        after = [max(v, floor) if math.isfinite(v) else v for v in after]
    x = list(range(len(ordered)))
    rejected = [i for i, s in enumerate(ordered) if s.get("rejected")]

    marker_size = 10 if len(ordered) > 120 else 22
    figure = Figure(figsize=(9.6, 4.0), dpi=110)
    FigureCanvasAgg(figure)
    axis = figure.add_subplot()
    axis.scatter(x, before, s=marker_size, marker="o", facecolors="none", edgecolors=BEFORE_COLOUR,
                 linewidths=0.9, label="before: registration only", zorder=2)
    axis.scatter(x, after, s=marker_size, marker="o", color=AFTER_COLOUR, linewidths=0, label="after: calibrated model", zorder=3)
    if rejected:
        axis.scatter([x[i] for i in rejected], [after[i] for i in rejected], s=marker_size * 4, marker="o",
                     facecolors="none", edgecolors=REJECTED_COLOUR, linewidths=1.4, label=f"rejected ({len(rejected)})", zorder=4)

    # minor ticks: the sample number (or file line) within its set-up; major ticks, without marks
    # and padded below them: the set-up labels at the centre of their samples
    lines = all(isinstance(s.get("line"), int) for s in ordered)
    step = _tick_step(len(ordered))
    ticks, tick_labels, centres, start = [], [], [], 0
    for index, (_, members) in enumerate(groups):
        if index:
            axis.axvline(start - 0.5, color=BOUNDARY_COLOUR, linewidth=0.8, linestyle="--", zorder=1)
        for local in range(0, len(members), step):
            at = start + local
            if (ticks and at - ticks[-1] < step / 2) or (local and start + len(members) - at <= step / 2 and index < len(groups) - 1):
                continue  # too close to the previous label or to the next set-up's first
            ticks.append(at)
            tick_labels.append(str(members[local]["line"] if lines else members[local].get("sample", local)))
        centres.append(start + (len(members) - 1) / 2)
        start += len(members)
    axis.xaxis.remove_overlapping_locs = False
    axis.set_xticks(ticks, tick_labels, minor=True, fontsize=7)
    axis.set_xticks(centres, [label for label, _ in groups], fontsize=9, fontweight="bold")
    axis.tick_params(axis="x", which="major", length=0, pad=14)
    axis.set_xlim(-0.5 - 0.01 * len(x), len(x) - 0.5 + 0.01 * len(x))
    if logarithmic:
        axis.set_yscale("log")
    else:
        axis.set_ylim(bottom=0)
    what = "file line" if lines else "sample number"
    set_ups = f"{len(groups)} set-up{'s' if len(groups) != 1 else ''}"
    axis.set_xlabel(f"set-up; {what} within it ({set_ups}, {len(ordered)} samples)", fontsize=9)
    axis.set_ylabel(f"residual per sample ({unit}{', log scale' if logarithmic else ''})", fontsize=9)
    axis.tick_params(axis="y", labelsize=8)
    axis.grid(axis="y", alpha=0.3, which="major")
    axis.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0, frameon=False)
    figure.subplots_adjust(left=0.085, right=0.79, bottom=0.17, top=0.96)  # fixed: tight_layout would cost a layout pass
    _turn_crowded_labels(figure, axis)
    return _png(figure)


def _png(figure: Any) -> bytes:
    """The figure as PNG bytes; zlib level 1: a tenth of the encoding time for a few per cent more bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", pil_kwargs={"compress_level": 1})
    return buffer.getvalue()


def _canvas(width: float, height: float) -> Any:
    """A figure on its own Agg canvas (matplotlib imported here)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(figure)
    return figure


def singular_values_png(document: dict) -> bytes | None:
    """The singular values of ``W · M · diag(tol)`` (``singular_values``), largest first, on a log axis, as a PNG.

    Two series: every column of ``M`` (open grey) and the kept columns (blue). A singular value
    ``σ_i`` is the change of the weighted readings, in noise units, along the parameter
    combination ``i`` at the size of the tolerances: below 1 (the dotted line) the readings see
    that combination less well than its tolerance. Values below ``1e-12 σ_max`` (numerically
    zero: combinations the readings cannot see) are drawn on the floor as triangles.

    Returns:
        The PNG's bytes, or None without singular values.
    """
    section = document.get("singular_values")
    if not isinstance(section, dict):
        return None
    every = [v for v in map(_length, section.get("all") or []) if math.isfinite(v)]
    kept = [v for v in map(_length, section.get("kept") or []) if math.isfinite(v)]
    if not every and not kept:
        return None
    top = max(every + kept)
    floor = top * 1e-12 if top > 0 else 1e-12
    figure = _canvas(9.6, 3.6)
    axis = figure.add_subplot()
    for values, style in ((every, {"marker": "o", "facecolors": "none", "edgecolors": BEFORE_COLOUR, "label": f"every column ({len(every)})"}),
                          (kept, {"marker": "o", "color": AFTER_COLOUR, "label": f"kept columns ({len(kept)})"})):
        shown = [i + 1 for i, v in enumerate(values) if v > floor]
        axis.scatter(shown, [v for v in values if v > floor], s=24, zorder=3, **style)
        zero = [i + 1 for i, v in enumerate(values) if v <= floor]
        if zero:
            colour = style.get("color", style.get("edgecolors"))
            axis.scatter(zero, [floor] * len(zero), s=26, marker="v", color=colour, zorder=3,
                         label=f"{len(zero)} numerically zero (< 1e-12 σ_max)")
    axis.set_yscale("log")
    axis.axhline(1.0, color="k", linestyle=":", linewidth=0.9, label="1: one noise sigma at the tolerances")
    if kept and min(kept) > 0:
        axis.set_title(f"condition number of the kept columns σ_max/σ_min = {max(kept) / min(kept):.4g}", fontsize=9)
    axis.set_xlabel("singular value number (largest first)", fontsize=9)
    axis.set_ylabel("σ of W·M·diag(tolerance)", fontsize=9)
    axis.tick_params(labelsize=8)
    axis.grid(True, which="major", alpha=0.3)
    axis.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0, frameon=False)
    figure.subplots_adjust(left=0.09, right=0.7, top=0.9, bottom=0.14)  # fixed: tight_layout would cost a layout pass
    return _png(figure)


def _length_residuals(document: dict) -> tuple[list[float], list[float]]:
    """The signed residual readings after calibration of every length column (m), and each one's stated noise (m)."""
    kinds = {s.get("label"): [c.get("kind") for c in s.get("components") or [] if isinstance(c, dict)]
             for s in document.get("setups") or [] if isinstance(s, dict)}
    noise = {s.get("label"): [_length(c.get("noise")) for c in s.get("components") or [] if isinstance(c, dict)]
             for s in document.get("setups") or [] if isinstance(s, dict)}
    values, sigmas = [], []
    for sample in document.get("samples") or []:
        if not isinstance(sample, dict) or not isinstance(sample.get("residual"), list):
            continue
        columns = kinds.get(sample.get("setup"), [])
        for c, value in enumerate(sample["residual"]):
            if c < len(columns) and columns[c] == "length" and math.isfinite(_length(value)):
                values.append(_length(value))
                sigmas.append(noise[sample.get("setup")][c])
    return values, sigmas


def residual_histogram_png(document: dict) -> bytes | None:
    """The histogram of the signed length residuals after calibration (every reading), as a PNG.

    The curve is the normal density of the instruments' stated noise (the RMS of their 1-sigma
    figures), scaled to the counts; it is drawn when it is comparable to the residuals (their
    standard deviation within a factor 3 of its sigma), else the legend says the ratio. Lengths
    in µm (mm from 1 mm).

    Returns:
        The PNG's bytes, or None when the samples carry no residual readings.
    """
    values, sigmas = _length_residuals(document)
    if len(values) < 2:
        return None
    import numpy as np

    scale, unit = length_unit(max(abs(v) for v in values))
    data = np.array(values) * scale
    noise = float(np.sqrt(np.mean(np.square([s for s in sigmas if math.isfinite(s)])))) * scale if any(map(math.isfinite, sigmas)) else math.nan
    spread = float(np.std(data))
    figure = _canvas(7.2, 3.4)
    axis = figure.add_subplot()
    bins = int(min(60, max(10, math.sqrt(len(data)) * 2)))
    counts, edges, _ = axis.hist(data, bins=bins, color=AFTER_COLOUR, alpha=0.75, edgecolor="white", linewidth=0.5,
                                 label=f"{len(data)} readings: mean {np.mean(data):.3g}, sd {spread:.3g} {unit}")
    if math.isfinite(noise) and noise > 0 and spread > 0 and 1 / 3 <= spread / noise <= 3:
        grid = np.linspace(min(edges[0], -3 * noise), max(edges[-1], 3 * noise), 200)
        width = edges[1] - edges[0]
        axis.plot(grid, len(data) * width * np.exp(-0.5 * (grid / noise) ** 2) / (noise * math.sqrt(2 * math.pi)), color="k",
                  linewidth=1.2, label=f"stated noise: normal, σ = {noise:.3g} {unit}")
    elif math.isfinite(noise) and noise > 0:
        ratio = spread / noise
        axis.plot([], [], " ", label=f"stated noise σ = {noise:.3g} {unit}: the residuals' sd is {ratio:.2g} times it")
    axis.set_xlabel(f"residual reading after calibration ({unit})", fontsize=9)
    axis.set_ylabel("readings", fontsize=9)
    axis.tick_params(labelsize=8)
    axis.grid(True, axis="y", alpha=0.3)
    axis.legend(fontsize=8, loc="upper left", frameon=False)
    axis.set_ylim(0, max(counts) * 1.35)
    figure.subplots_adjust(left=0.09, right=0.97, top=0.95, bottom=0.15)
    return _png(figure)


def identified_png(document: dict) -> bytes | None:
    """The kept parameters' identified values with ± 2 sigma error bars, and the true values of a simulation, as a PNG.

    Every value is divided by the parameter's tolerance, so that lengths, angles and ratios share
    one axis (1: at the tolerance, the dotted lines). Blue dots with bars: identified ± 2 sigma;
    black crosses: the simulated true value; a red dot: flagged beyond tolerance, an open dot: flagged
    not significant (:mod:`kincal.report.headline`: ``|v| - 2σ > tolerance``, ``|v| <= 2σ``).

    Returns:
        The PNG's bytes, or None when no parameter was kept.
    """
    entries = [e for e in document.get("error_sources") or [] if isinstance(e, dict) and e.get("status") == "kept"
               and math.isfinite(_length(e.get("identified"))) and _length(e.get("tolerance")) > 0]
    if not entries:
        return None
    tolerance = [_length(e["tolerance"]) for e in entries]
    value = [_length(e["identified"]) / t for e, t in zip(entries, tolerance)]
    sigma = [_length(e.get("sigma")) / t if math.isfinite(_length(e.get("sigma"))) else 0.0 for e, t in zip(entries, tolerance)]
    truth = [_length(e.get("true")) / t for e, t in zip(entries, tolerance)]
    x = list(range(len(entries)))
    figure = _canvas(max(6.0, min(10.0, 2.5 + 0.25 * len(entries))), 4.4)
    axis = figure.add_subplot()
    axis.axhline(0.0, color="0.6", linewidth=0.8)
    for level in (-1.0, 1.0):
        axis.axhline(level, color="k", linestyle=":", linewidth=0.9)
    axis.errorbar(x, value, yerr=[2 * s for s in sigma], fmt="none", ecolor=AFTER_COLOUR, elinewidth=1.2, capsize=3, zorder=2)
    flags = [entry_flags(e)[1] for e in entries]
    beyond = [BEYOND_TOLERANCE in f for f in flags]
    null = [NOT_SIGNIFICANT in f for f in flags]
    plain = [i for i in x if not beyond[i] and not null[i]]
    axis.scatter([x[i] for i in plain], [value[i] for i in plain], s=28, color=AFTER_COLOUR, zorder=3, label="identified ± 2σ")
    if any(null):
        axis.scatter([i for i in x if null[i]], [value[i] for i in x if null[i]], s=28, facecolors="white", edgecolors=AFTER_COLOUR,
                     zorder=3, label="not significant (within 2σ of zero)")
    if any(beyond):
        axis.scatter([i for i in x if beyond[i]], [value[i] for i in x if beyond[i]], s=34, color=REJECTED_COLOUR, zorder=4,
                     label="beyond tolerance (|value| − 2σ > tolerance)")
    if any(math.isfinite(t) for t in truth):
        axis.scatter([i for i in x if math.isfinite(truth[i])], [t for t in truth if math.isfinite(t)], s=46, marker="x",
                     color="k", linewidths=1.3, zorder=5, label="true (simulated)")
    axis.set_xticks(x, [str(e.get("name", "?")) for e in entries], rotation=60, ha="right", rotation_mode="anchor", fontsize=7.5)
    axis.set_xlim(-0.7, len(x) - 0.3)
    axis.set_ylabel("value / tolerance", fontsize=9)
    axis.tick_params(axis="y", labelsize=8)
    axis.grid(True, axis="y", alpha=0.3)
    axis.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0, frameon=False)
    figure.tight_layout()
    return _png(figure)


def component_figure_png(document: dict) -> bytes | None:
    """Per-axis residuals after calibration of the set-ups read in several length columns (a tracker's x, y, z), as a PNG.

    One panel per column name (``x``, ``y``, ``z``): the signed residual of each sample after
    calibration, samples in the order of the document, with the column's RMS in the panel's
    title; lengths in µm (mm from 1 mm).

    Returns:
        The PNG's bytes, or None when no set-up has two or more length columns.
    """
    setups = {s.get("label"): [c for c in s.get("components") or [] if isinstance(c, dict)]
              for s in document.get("setups") or [] if isinstance(s, dict)}
    wanted = {label: [i for i, c in enumerate(columns) if c.get("kind") == "length"] for label, columns in setups.items()}
    wanted = {label: columns for label, columns in wanted.items() if len(columns) >= 2}
    if not wanted:
        return None
    names: list[str] = []
    for label, columns in wanted.items():
        names += [setups[label][i].get("name", str(i)) for i in columns if setups[label][i].get("name", str(i)) not in names]
    series: dict[str, tuple[list[int], list[float]]] = {name: ([], []) for name in names}
    index = 0
    for sample in document.get("samples") or []:
        if not isinstance(sample, dict) or sample.get("setup") not in wanted or not isinstance(sample.get("residual"), list):
            continue
        for i in wanted[sample["setup"]]:
            if i < len(sample["residual"]):
                xs, ys = series[setups[sample["setup"]][i].get("name", str(i))]
                xs.append(index)
                ys.append(_length(sample["residual"][i]))
        index += 1
    largest = max((abs(v) for _, ys in series.values() for v in ys if math.isfinite(v)), default=0.0)
    scale, unit = length_unit(largest)
    figure = _canvas(9.6, 1.1 + 1.6 * len(names))
    axes = figure.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for axis, name in zip(axes, names):
        xs, ys = series[name]
        shown = [y * scale for y in ys]
        rms = math.sqrt(sum(v * v for v in shown) / len(shown)) if shown else math.nan
        axis.axhline(0.0, color="0.6", linewidth=0.8)
        axis.plot(xs, shown, "o", markersize=3, color=AFTER_COLOUR)
        axis.set_ylabel(f"{name} ({unit})", fontsize=9)
        axis.set_title(f"{name}: RMS {rms:.3g} {unit}", fontsize=8.5, loc="right")  # the left is the axis' offset text (1e-10)
        axis.tick_params(labelsize=8)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel("sample (every set-up read in these columns, in order)", fontsize=9)
    height = figure.get_size_inches()[1]
    figure.subplots_adjust(left=0.075, right=0.985, bottom=0.55 / height, top=1 - 0.32 / height, hspace=0.3)  # fixed, as above
    return _png(figure)
