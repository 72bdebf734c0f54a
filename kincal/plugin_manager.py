"""Deprecated: the 0.1 path of the plugin manager; import from :mod:`kincal.plugin` instead.

Kept, as a thin alias of :mod:`kincal.plugin.manager`, through 0.2 and removed in 0.3. Importing it emits a
``DeprecationWarning`` naming the new import (``from kincal.plugin import build_plugin_manager, load_registry, ...``).
"""

from __future__ import annotations

import warnings

from kincal.plugin.manager import (  # noqa: F401
    BUILTIN_PLUGINS,
    DISABLE_AUTOLOAD_ENV,
    ENTRY_POINT_GROUP,
    KincalPluginManager,
    Origin,
    Registry,
    build_plugin_manager,
    default_registry,
    describe_plugins,
    load_machine,
    load_registry,
)

__all__ = ["BUILTIN_PLUGINS", "DISABLE_AUTOLOAD_ENV", "ENTRY_POINT_GROUP", "KincalPluginManager", "Origin", "Registry", "build_plugin_manager", "default_registry", "describe_plugins", "load_machine", "load_registry"]

warnings.warn(
    "kincal.plugin_manager is deprecated and will be removed in kincal 0.3; import from kincal.plugin instead "
    "(from kincal.plugin import build_plugin_manager, load_registry, ...)",
    DeprecationWarning,
    stacklevel=2,
)
