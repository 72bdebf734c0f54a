"""Deprecated: the 0.1 path of the toleranced unknowns; import from :mod:`kincal.plugin` instead.

Kept, as a thin alias of :mod:`kincal.model.parameters`, through 0.2 and removed in 0.3. Importing it emits a
``DeprecationWarning`` naming the new import (``from kincal.plugin import Parameter``).
"""

from __future__ import annotations

import warnings

from kincal.model.parameters import (  # noqa: F401
    COMPONENTS,
    ROTATIONS,
    TRANSLATIONS,
    Parameter,
    component_kind,
)

__all__ = ["COMPONENTS", "Parameter", "ROTATIONS", "TRANSLATIONS", "component_kind"]

warnings.warn(
    "kincal.parameters is deprecated and will be removed in kincal 0.3; import from kincal.plugin instead "
    "(from kincal.plugin import Parameter)",
    DeprecationWarning,
    stacklevel=2,
)
