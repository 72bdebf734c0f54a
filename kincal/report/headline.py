"""What a calibration determined: each identified parameter's flags and the headline of the report.

Read from a ``kincal-results`` document (``docs/results-schema.md``) alone, so that the report,
the terminal and an old ``results.json`` say the same.

A kept parameter with value ``v`` and standard deviation ``σ`` is

- **significant** when ``|v| > 2σ``: the readings tell it from zero;
- **not significant** when ``|v| <= 2σ``: within two sigma of zero, not told from zero by these
  readings (its value is no evidence of an error, whatever its size);
- **beyond tolerance** when ``|v| - 2σ > tolerance``: even the near end of its ``±2σ`` interval
  lies beyond its tolerance. Only a machine's error source is judged so; an instrument's own
  (its registration: frames, target offsets, ball-bar set-up errors) has a tolerance that only
  scales the fit, and is never flagged. A value beyond tolerance is significant (``|v| > tol + 2σ``),
  so the flags never contradict.

"Significant" is not the plan's "pinned" (``docs/planning.md``: a predicted sigma below a third of
the tolerance): a value near zero with a small sigma is pinned there and not significant here —
these readings show it is small, not that it is an error.

The headline counts the significant and not significant error sources of the machine and, apart, of
each instrument's registration, and gives the accuracy ``results.json`` holds: the training
residual after calibration, held-out and cross-validated residuals, and the compensation's
expected residual.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from kincal.identification.options import PARAMETER_SET_LABELS
from kincal.report.units import finite_number as _number
from kincal.report.units import length_unit

SIGNIFICANCE = 2.0
"""``k``: a value is significant when ``|v| > k σ``, beyond tolerance when ``|v| - k σ > tolerance``."""
NOT_SIGNIFICANT = "not significant"
BEYOND_TOLERANCE = "beyond tolerance"
FLAGS = (NOT_SIGNIFICANT, BEYOND_TOLERANCE)
"""Every flag ``error_sources[].flags`` may hold, in the order they are listed."""
NO_HELD_OUT = "no held-out samples: the accuracy on poses the fit did not use is not measured (held-out readings or cross-validation would)"


def is_registration(entry: dict[str, Any]) -> bool:
    """An instrument's own error source (its ``source`` names an instrument entry, not ``machine``)."""
    return entry.get("source", "machine") != "machine"


def significant(value: float | None, sigma: float | None) -> bool | None:
    """``|value| > 2 σ``; None when either is unknown."""
    if value is None or sigma is None:
        return None
    return abs(value) > SIGNIFICANCE * sigma


def parameter_flags(entry: dict[str, Any]) -> tuple[bool | None, list[str]]:
    """``(significant, flags)`` of an ``error_sources`` entry, from its ``identified``, ``sigma``, ``tolerance``, ``source``.

    ``significant`` is None, and ``flags`` empty, unless the entry is kept with a finite value and
    sigma. ``flags`` holds ``not significant`` (``|v| <= 2σ``) or, for a machine's error source,
    ``beyond tolerance`` (``|v| - 2σ > tolerance``), never both.
    """
    if entry.get("status", "kept") != "kept":
        return None, []
    value, sigma, tolerance = (_number(entry.get(key)) for key in ("identified", "sigma", "tolerance"))
    told = significant(value, sigma)
    if told is None:
        return None, []
    if not told:
        return False, [NOT_SIGNIFICANT]
    if not is_registration(entry) and tolerance is not None and tolerance > 0 and abs(value) - SIGNIFICANCE * sigma > tolerance:
        return True, [BEYOND_TOLERANCE]
    return True, []


def entry_flags(entry: dict[str, Any]) -> tuple[bool | None, list[str]]:
    """The entry's stored ``significant`` and ``flags`` when it has them, else :func:`parameter_flags` (a document written before)."""
    if "flags" in entry and isinstance(entry["flags"], list):
        stored = entry.get("significant")
        return (stored if isinstance(stored, bool) else None), [str(f) for f in entry["flags"]]
    return parameter_flags(entry)


@dataclass
class Group:
    """The error sources of the machine, or of one instrument's registration.

    Attributes:
        label: ``machine`` or the instrument entry's label (``bb``, ``mocap``).
        significant, not_significant, beyond: the kept entries of each kind (``beyond`` among ``significant``).
        unknown: kept entries without a finite value or sigma.
        pruned: unobservable or correlated entries (not identified).
        excluded: entries outside the fitted parameter set.
    """

    label: str
    significant: list[dict[str, Any]] = field(default_factory=list)
    not_significant: list[dict[str, Any]] = field(default_factory=list)
    beyond: list[dict[str, Any]] = field(default_factory=list)
    unknown: list[dict[str, Any]] = field(default_factory=list)
    pruned: int = 0
    excluded: int = 0

    @property
    def kept(self) -> int:
        return len(self.significant) + len(self.not_significant) + len(self.unknown)


@dataclass(frozen=True)
class Accuracy:
    """One residual figure of the headline (lengths in m).

    Attributes:
        label: what it is (``training``, ``held-out (DIR)``, ``cross-validation``, ``compensation (C)``).
        rms: the RMS per sample after calibration (or after compensation), m.
        before: the same with registration only, m; None when not known.
        max: the largest per-sample residual, m; None when not known.
        count: the samples it is over; None when not known.
        note: what the figure means, in a few words.
    """

    label: str
    rms: float
    before: float | None = None
    max: float | None = None
    count: int | None = None
    note: str = ""


@dataclass(frozen=True)
class Headline:
    """What the calibration determined (:func:`headline`)."""

    machine: Group
    registration: list[Group]
    accuracy: list[Accuracy]
    residual_ratio: float | None

    @property
    def empty(self) -> bool:
        return not (self.machine.kept or self.registration or self.accuracy)

    @property
    def held_out(self) -> bool:
        """A figure on samples the fit did not use (held-out or cross-validated) is among :attr:`accuracy`."""
        return any(f.label.startswith(("held-out", "cross-validation")) for f in self.accuracy)


def _groups(document: dict[str, Any]) -> tuple[Group, list[Group]]:
    machine, registration = Group("machine"), {}
    for entry in document.get("error_sources") or []:
        if not isinstance(entry, dict):
            continue
        source = str(entry.get("source", "machine"))
        group = registration.setdefault(source, Group(source)) if is_registration(entry) else machine
        status = entry.get("status")
        if status == "excluded":
            group.excluded += 1
            continue
        if status != "kept":
            group.pruned += 1
            continue
        told, flags = entry_flags(entry)
        if told is None:
            group.unknown.append(entry)
        elif told:
            group.significant.append(entry)
            if BEYOND_TOLERANCE in flags:
                group.beyond.append(entry)
        else:
            group.not_significant.append(entry)
    return machine, list(registration.values())


def _stats(block: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    if not isinstance(block, dict):
        return {}, {}
    before, after = block.get("before"), block.get("after")
    return (before if isinstance(before, dict) else {}), (after if isinstance(after, dict) else {})


def _accuracy(document: dict[str, Any]) -> list[Accuracy]:
    residuals = document.get("residuals") if isinstance(document.get("residuals"), dict) else {}
    fit = document.get("fit") if isinstance(document.get("fit"), dict) else {}
    figures = []
    before, after = _stats(residuals.get("training"))
    if _number(after.get("rms")) is not None:
        figures.append(Accuracy("training samples", _number(after["rms"]), _number(before.get("rms")), _number(after.get("max")), after.get("count"),
                                "on the samples the fit used (optimistic)"))
    validation = residuals.get("validation")
    for held in validation if isinstance(validation, list) else [validation]:
        before, after = _stats(held)
        if _number(after.get("rms")) is not None:
            source = held.get("source") or held.get("file")
            session = {"new": "another session: the instrument registered again on them", "same": "the same session"}.get(held.get("session"))
            figures.append(Accuracy(f"held-out samples ({source})" if source else "held-out samples", _number(after["rms"]), _number(before.get("rms")),
                                    _number(after.get("max")), after.get("count"),
                                    f"on samples the fit did not use, {session}" if session else "on samples the fit did not use"))
    figures += _cross_validated(residuals, fit)
    figures += _compensated(document)
    return figures


def _cross_validated(residuals: dict[str, Any], fit: dict[str, Any]) -> list[Accuracy]:
    """The held-out RMS of the fitted parameter set: ``residuals.cross_validation``, else what ``parameters: auto`` compared."""
    label = fit.get("label") or PARAMETER_SET_LABELS.get(str(fit.get("parameters")))
    registration_only = PARAMETER_SET_LABELS["none"]
    cv = residuals.get("cross_validation")
    if isinstance(cv, dict) and isinstance(cv.get("results"), dict):
        results = {str(v.get("label")): v for v in cv["results"].values() if isinstance(v, dict)}
        own = results.get(str(label))
        if own is not None and _number(own.get("rms")) is not None:
            return [Accuracy(f"cross-validation ({cv.get('folds', '?')}-fold)", _number(own["rms"]),
                             _number((results.get(registration_only) or {}).get("rms")), _number(own.get("max")), None,
                             f"each fold held out in turn ({label})")]
    choice = fit.get("choice")
    if isinstance(choice, dict) and isinstance(choice.get("scores"), dict):
        scores = choice["scores"]
        own = _number(scores.get(str(choice.get("chosen"))))
        if own is not None:
            how = ", each fold scored as a new session" if choice.get("session") == "new" else ""
            return [Accuracy("cross-validation", own, _number(scores.get(registration_only)), None, None,
                             f"each fold held out in turn ({choice.get('chosen')}, as parameters: auto compared it{how})")]
    return []


def _compensated(document: dict[str, Any]) -> list[Accuracy]:
    """The compensation's expected residual (``predicted_validation_rms``) of the strategy the commands were computed with."""
    section = document.get("compensation")
    if not isinstance(section, dict):
        return []
    figures = []
    for entry in section.get("residuals") or []:
        if not isinstance(entry, dict) or entry.get("strategy") != section.get("strategy"):
            continue
        predicted = _number(entry.get("predicted_validation_rms"))
        if predicted is not None:
            figures.append(Accuracy(f"compensation ({entry.get('label') or entry.get('strategy')})", predicted,
                                    note="the tool position error expected after compensation"))
    return figures


def headline(document: dict[str, Any]) -> Headline:
    """The headline of a ``kincal-results`` document: significant and not significant error sources, and the accuracy it holds."""
    machine, registration = _groups(document)
    return Headline(machine, registration, _accuracy(document), _number(document.get("residual_ratio")))


def accuracy_text(figure: Accuracy) -> str:
    """``training: 2.375 mm after calibration, 3.368 mm before (registration only); max 5.191 mm; 37 samples: on the ...``.

    Lengths in µm, or in mm when the largest of the line is 1 mm or more (:func:`kincal.report.units.length_unit`).
    """
    scale, unit = length_unit(max(abs(v) for v in (figure.rms, figure.before or 0.0, figure.max or 0.0)))
    def length(value: float) -> str:
        return f"{value * scale:.4g} {unit}"
    text = f"{figure.label}: {length(figure.rms)}"
    if figure.label.startswith("compensation"):
        text += " after compensation"
    else:
        text += " after calibration"
        if figure.before is not None:
            text += f", {length(figure.before)} before (registration only)"
    if figure.max is not None:
        text += f"; max {length(figure.max)}"
    if figure.count is not None:
        text += f"; {figure.count} samples"
    return text + (f": {figure.note}" if figure.note else "")


def _indices(entries: list[dict[str, Any]]) -> str:
    return ", ".join(str(e.get("index", e.get("name", "?"))) for e in entries)


def group_lines(group: Group) -> list[str]:
    """A group's counts, one line each, with the ES numbers: significant, not significant, (machine) beyond tolerance."""
    lines = [f"{len(group.significant)} significant (|v| > 2σ)" + (f": ES {_indices(group.significant)}" if group.significant else ""),
             f"{len(group.not_significant)} not significant (|v| <= 2σ: not told from zero)"
             + (f": ES {_indices(group.not_significant)}" if group.not_significant else "")]
    if group.unknown:
        lines.append(f"{len(group.unknown)} without a sigma: ES {_indices(group.unknown)}")
    if group.label == "machine":
        lines.append(f"{len(group.beyond)} beyond tolerance (|v| - 2σ > tolerance)" + (f": ES {_indices(group.beyond)}" if group.beyond else ""))
    return lines


def _not_identified(group: Group) -> str:
    parts = [f"{group.pruned} pruned"] if group.pruned else []
    if group.excluded:
        parts.append(f"{group.excluded} not in the parameter set")
    return f" ({', '.join(parts)})" if parts else ""


def headline_lines(document: dict[str, Any]) -> list[str]:
    """The headline as the first lines of the terminal output (ES by number, lengths in µm or mm)."""
    summary = headline(document)
    if summary.empty:
        return []
    lines = ["what this calibration determined:"]
    machine = summary.machine
    if machine.kept:
        lines.append(f"  machine: {machine.kept} error sources identified{_not_identified(machine)}")
        lines += [f"    {line}" for line in group_lines(machine)]
    for group in summary.registration:
        lines.append(f"  registration of the instrument {group.label}: {group.kept} identified{_not_identified(group)}, "
                     "not judged against a machine tolerance")
        lines += [f"    {line}" for line in group_lines(group)]
    if summary.accuracy:
        lines.append("  accuracy, RMS per sample:")
        lines += [f"    {accuracy_text(figure)}" for figure in summary.accuracy]
        if not summary.held_out:
            lines.append(f"    {NO_HELD_OUT}")
    if summary.residual_ratio is not None and not 1 / 3 <= summary.residual_ratio <= 3:
        lines.append(f"  residual ratio s = {summary.residual_ratio:.3g} (1 when the noise model is right): every sigma is scaled by s")
    return lines
