"""Deprecated: the 0.1 path of the hooks; import from :mod:`kincal.plugin` instead.

Kept, as a thin alias of :mod:`kincal.plugin.hookspecs`, through 0.2 and removed in 0.3. Importing it emits a
``DeprecationWarning`` naming the new import (``from kincal.plugin import hookimpl``).
"""

from __future__ import annotations

import warnings

from kincal.plugin.hookspecs import (  # noqa: F401
    PROJECT,
    hookimpl,
    hookspec,
    kincal_error_function_bases,
    kincal_instruments,
    kincal_machine_dirs,
)

__all__ = ["PROJECT", "hookimpl", "hookspec", "kincal_error_function_bases", "kincal_instruments", "kincal_machine_dirs"]

warnings.warn(
    "kincal.hookspecs is deprecated and will be removed in kincal 0.3; import from kincal.plugin instead "
    "(from kincal.plugin import hookimpl)",
    DeprecationWarning,
    stacklevel=2,
)
