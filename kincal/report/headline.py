"""What a calibration determined: each identified parameter's flags.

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
"""

from __future__ import annotations

import math
from typing import Any

SIGNIFICANCE = 2.0
"""``k``: a value is significant when ``|v| > k σ``, beyond tolerance when ``|v| - k σ > tolerance``."""
NOT_SIGNIFICANT = "not significant"
BEYOND_TOLERANCE = "beyond tolerance"
FLAGS = (NOT_SIGNIFICANT, BEYOND_TOLERANCE)
"""Every flag ``error_sources[].flags`` may hold, in the order they are listed."""


def _number(value: Any) -> float | None:
    """``value`` as a finite float, or None."""
    if isinstance(value, bool):
        return None
    try:
        result = float(value)
    except (TypeError, ValueError):
        return None
    return result if math.isfinite(result) else None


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
