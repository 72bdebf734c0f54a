"""Deprecated: the 0.1 path of the instrument contract; import from :mod:`kincal.plugin` instead.

Kept, as a thin alias of :mod:`kincal.plugin.instrument`, through 0.2 and removed in 0.3. Importing it emits a
``DeprecationWarning`` naming the new import (``from kincal.plugin import Instrument, Setup, Option, BlockReader, ...``).
"""

from __future__ import annotations

import warnings

from kincal.plugin.instrument import (  # noqa: F401
    BlockReader,
    Instrument,
    Option,
    Setup,
    SetupT,
    key_path,
    perpendicular_axes,
    translation_poses,
)

__all__ = ["BlockReader", "Instrument", "Option", "Setup", "SetupT", "key_path", "perpendicular_axes", "translation_poses"]

warnings.warn(
    "kincal.instrument is deprecated and will be removed in kincal 0.3; import from kincal.plugin instead "
    "(from kincal.plugin import Instrument, Setup, Option, BlockReader, ...)",
    DeprecationWarning,
    stacklevel=2,
)
