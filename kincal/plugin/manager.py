"""Loading plugins and collecting what they register.

Load order (each step can only add, a duplicate name is an error naming both owners):

1. the built-in plugins, from the explicit tuple :data:`BUILTIN_PLUGINS`;
2. installed plugins: entry points of the ``kincal`` group (a distribution ``kincal-NAME``),
   unless switched off by ``autoload=False`` or the environment variable
   ``KINCAL_DISABLE_PLUGIN_AUTOLOAD``;
3. plugin files given by path (``--plugins-dir``): a ``.py`` file, or every ``.py`` file of a
   folder in name order, each imported under a module name of its own.

Then every hook implementation is checked against :mod:`kincal.plugin.hookspecs` (a misspelt hook is
a :class:`PluginError`), and :func:`load_registry` validates what the hooks return. Nothing is
loaded at import time.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import pluggy

from kincal.errors import PluginError, UnknownNameError
from kincal.model.basis import ErrorFunctionBasis
from kincal.model.machine import Machine, read_machine
from kincal.plugin import hookspecs
from kincal.plugin.instrument import Instrument, Option

BUILTIN_PLUGINS = (
    "kincal.plugins.bases",
    "kincal.plugins.bundled_machines",
    "kincal.instruments.ballbar",
    "kincal.instruments.laser_interferometer",
    "kincal.instruments.laser_tracker",
    "kincal.instruments.motion_capture",
    "kincal.instruments.r_test",
    "kincal.instruments.sphere_probe",
    "kincal.instruments.touch_probe",
)
ENTRY_POINT_GROUP = "kincal"
DISABLE_AUTOLOAD_ENV = "KINCAL_DISABLE_PLUGIN_AUTOLOAD"
INSTRUMENT_METHODS = ("error_sources", "parse_setup", "trajectory", "equation", "noise")
BASIS_METHODS = ("suffixes", "functions", "coefficient_scale")


class KincalPluginManager(pluggy.PluginManager):
    """pluggy's plugin manager with kincal's hooks, checking every plugin it registers.

    Besides pluggy's checks (a hook's arguments must be those of its spec), a plugin may not
    have a ``kincal_*`` function without the :data:`kincal.plugin.hookspecs.hookimpl` marker: pluggy
    would silently ignore it.
    """

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT)
        self.add_hookspecs(hookspecs)

    def register(self, plugin: object, name: str | None = None) -> str | None:
        """Register ``plugin`` as pluggy does, raising :class:`PluginError` for a bad plugin."""
        label = name or getattr(plugin, "__name__", repr(plugin))
        for attribute, value in inspect.getmembers(plugin, inspect.isfunction):
            if attribute.startswith(f"{hookspecs.PROJECT}_") and not hasattr(value, f"{hookspecs.PROJECT}_impl"):
                raise PluginError(
                    f"function '{attribute}' of plugin '{label}' is not marked as a hook; "
                    "decorate it with @hookimpl (from kincal.plugin.hookspecs import hookimpl)",
                    _file_of(plugin),
                )
        try:
            return super().register(plugin, name)
        except pluggy.PluginValidationError as error:
            raise PluginError(self._invalid_hook(plugin, label, error), _file_of(plugin)) from None
        except ValueError as error:
            raise PluginError(f"plugin '{label}' cannot be registered: {error}", _file_of(plugin)) from None

    def _invalid_hook(self, plugin: object, label: str, error: pluggy.PluginValidationError) -> str:
        """A one-line message for pluggy's (multi-line) error about a hook implementation."""
        for attribute, function in inspect.getmembers(plugin, inspect.isfunction):
            caller = getattr(self.hook, attribute, None)
            if caller is None or caller.spec is None or not hasattr(function, f"{hookspecs.PROJECT}_impl"):
                continue
            extra = [a for a in inspect.signature(function).parameters if a not in caller.spec.argnames]
            if extra:
                return (
                    f"hook '{attribute}' of plugin '{label}' takes {', '.join(extra)}, which its spec does not have; "
                    f"the spec is {attribute}({', '.join(caller.spec.argnames)})"
                )
        return f"plugin '{label}' has an invalid hook: {' '.join(str(error).split())}"


def build_plugin_manager(*, autoload: bool | None = None, plugin_paths: Sequence[Path] = ()) -> pluggy.PluginManager:
    """A plugin manager with the built-in, installed and file plugins registered.

    Args:
        autoload: load the entry points of the ``kincal`` group; None (default): unless the
            environment variable ``KINCAL_DISABLE_PLUGIN_AUTOLOAD`` is set.
        plugin_paths: plugin files, or folders whose ``.py`` files are all plugins.

    Raises:
        PluginError: a plugin cannot be imported, has a misspelt or ill-signed hook, or a
            ``kincal_*`` function without the ``@hookimpl`` marker; a plugin path is missing.
    """
    pm = KincalPluginManager()
    for module_name in BUILTIN_PLUGINS:
        pm.register(importlib.import_module(module_name), module_name)
    if autoload is None:
        autoload = not os.environ.get(DISABLE_AUTOLOAD_ENV)
    if autoload:
        try:
            pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
        except PluginError:
            raise
        except Exception as error:  # an installed plugin's own import error: report it in one line
            raise PluginError(
                f"an installed plugin (entry point group '{ENTRY_POINT_GROUP}') failed to load: "
                f"{type(error).__name__}: {error}; set {DISABLE_AUTOLOAD_ENV}=1 to skip installed plugins"
            ) from error
    for path in dict.fromkeys(_plugin_files(plugin_paths)):
        pm.register(_import_file(path), str(path))
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as error:
        raise _unknown_hook(pm, error.plugin) from None
    return pm


@dataclass(frozen=True)
class Origin:
    """Where a registered name came from.

    Attributes:
        plugin: the plugin's name in the plugin manager (module name, entry point name or path).
        location: how it was loaded: ``built-in <file>``, ``entry point of <distribution>
            <version>``, or ``file <path>``.
    """

    plugin: str
    location: str

    def __str__(self) -> str:
        return f"plugin '{self.plugin}' ({self.location})"


@dataclass(frozen=True)
class Registry:
    """Everything the plugins registered, validated.

    Attributes:
        instruments: instrument classes by name.
        bases: error-function basis classes by name.
        machine_dirs: folders of machines, in load order.
        instrument_origins: the plugin each instrument came from.
        basis_origins: the plugin each basis came from.
        machine_dir_origins: the plugin each machine folder came from.
    """

    instruments: dict[str, type[Instrument[Any]]] = field(default_factory=dict)
    bases: dict[str, type[ErrorFunctionBasis]] = field(default_factory=dict)
    machine_dirs: list[Path] = field(default_factory=list)
    instrument_origins: dict[str, Origin] = field(default_factory=dict)
    basis_origins: dict[str, Origin] = field(default_factory=dict)
    machine_dir_origins: dict[Path, Origin] = field(default_factory=dict)

    def instrument(self, name: str, where: str = "") -> type[Instrument[Any]]:
        """The instrument class called ``name``.

        Raises:
            UnknownNameError: no plugin provides it (the available names are listed).
        """
        if name not in self.instruments:
            raise UnknownNameError("instrument", name, sorted(self.instruments), where)
        return self.instruments[name]

    def basis(self, name: str, where: str = "") -> type[ErrorFunctionBasis]:
        """The error-function basis class called ``name``.

        Raises:
            UnknownNameError: no plugin provides it (the available names are listed).
        """
        if name not in self.bases:
            raise UnknownNameError("basis", name, sorted(self.bases), where)
        return self.bases[name]


def load_registry(pm: pluggy.PluginManager) -> Registry:
    """Call the registration hooks plugin by plugin and validate what they return.

    Raises:
        PluginError: a hook returned something other than a list; a class breaks its contract
            (the message says what is missing); a name or folder is registered twice (the
            message names both plugins); a machine folder does not exist.
    """
    registry = Registry()
    for origin, cls in _registered(pm, "kincal_instruments"):
        problems = _instrument_problems(cls)
        if problems:
            raise PluginError(
                f"instrument class {_qualified(cls)} of {origin} breaks the instrument contract: {'; '.join(problems)}"
            )
        _add(registry.instruments, registry.instrument_origins, cls.name, cls, origin, "instrument")
    for origin, cls in _registered(pm, "kincal_error_function_bases"):
        problems = _basis_problems(cls)
        if problems:
            raise PluginError(f"basis class {_qualified(cls)} of {origin} breaks the basis contract: {'; '.join(problems)}")
        _add(registry.bases, registry.basis_origins, cls.name, cls, origin, "basis")
    for origin, item in _registered(pm, "kincal_machine_dirs"):
        if not isinstance(item, (str, os.PathLike)):
            raise PluginError(f"kincal_machine_dirs of {origin} returned {item!r}; expected a folder path")
        folder = Path(item).resolve()
        if not folder.is_dir():
            raise PluginError(f"machine folder {folder} of {origin} does not exist")
        if folder in registry.machine_dir_origins:
            raise PluginError(f"machine folder {folder} is registered by {registry.machine_dir_origins[folder]} and by {origin}")
        registry.machine_dirs.append(folder)
        registry.machine_dir_origins[folder] = origin
    return registry


@functools.cache
def default_registry() -> Registry:
    """The registry of the default plugin manager (built once, on first use)."""
    return load_registry(build_plugin_manager())


def load_machine(path: str | Path, bases: Mapping[str, type[ErrorFunctionBasis]] | None = None, tool: str | None = None) -> Machine:
    """Load a machine from its YAML file or a bare URDF (:func:`kincal.model.machine.read_machine`).

    Args:
        path: ``NAME.yaml`` (with its URDF) or ``NAME.urdf``.
        bases: error-function bases by name (default: those of the plugins).
        tool: for a bare URDF, the tool link (default: the end of the longest chain).
    """
    return read_machine(path, default_registry().bases if bases is None else bases, tool)


def describe_plugins(pm: pluggy.PluginManager, registry: Registry) -> str:
    """The text of ``kincal plugins``: each plugin, where it was loaded from, what it provides."""
    lines = []
    for name, plugin in pm.list_name_plugin():
        origin = _origin(pm, plugin)
        lines.append(f"{name}  ({origin.location})")
        provided = [
            ("instruments", [k for k, o in registry.instrument_origins.items() if o.plugin == name]),
            ("bases", [k for k, o in registry.basis_origins.items() if o.plugin == name]),
            ("machine folders", [str(k) for k, o in registry.machine_dir_origins.items() if o.plugin == name]),
        ]
        shown = [f"  {kind}: {', '.join(names)}" for kind, names in provided if names]
        lines += shown or ["  (provides nothing)"]
    return "\n".join(lines)


def _file_of(plugin: object) -> str:
    return str(getattr(plugin, "__file__", "") or "")


def _plugin_files(paths: Sequence[Path]) -> list[Path]:
    files = []
    for given in paths:
        path = Path(given).resolve()
        if path.is_dir():
            files += sorted(p for p in path.glob("*.py") if p.is_file())
        elif path.is_file() and path.suffix == ".py":
            files.append(path)
        else:
            raise PluginError("no such plugin file or folder; expected a .py file or a folder of .py files", str(given))
    return files


def _import_file(path: Path) -> ModuleType:
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:12]
    module_name = f"kincal_plugin_file_{path.stem}_{digest}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, path)
    assert spec is not None and spec.loader is not None  # a .py path always has a source loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as error:  # the plugin file's own error: report it in one line
        del sys.modules[module_name]
        line = f":{error.lineno}" if isinstance(error, SyntaxError) and error.lineno else ""
        raise PluginError(f"cannot import plugin file: {type(error).__name__}: {error}", f"{path}{line}") from error
    return module


def _unknown_hook(pm: pluggy.PluginManager, plugin: object) -> PluginError:
    """The error for a hook implementation that matches no hook spec (a misspelt hook)."""
    known = sorted(name for name, caller in vars(pm.hook).items() if not name.startswith("_") and caller.has_spec())
    unknown = [
        name
        for name, caller in vars(pm.hook).items()
        if not name.startswith("_") and not caller.has_spec() and any(i.plugin is plugin for i in caller.get_hookimpls())
    ]
    return PluginError(
        f"unknown hook '{unknown[0]}' in plugin '{pm.get_name(plugin)}'; hooks: {', '.join(known)}", _file_of(plugin)
    )


def _origin(pm: pluggy.PluginManager, plugin: object) -> Origin:
    name = pm.get_name(plugin) or repr(plugin)
    for registered, dist in pm.list_plugin_distinfo():
        if registered is plugin:
            return Origin(name, f"entry point of {dist.project_name} {dist.version}")
    file = _file_of(plugin)
    if name in BUILTIN_PLUGINS:
        return Origin(name, f"built-in {file}")
    return Origin(name, f"file {file}" if file else f"object {type(plugin).__name__}")


def _registered(pm: pluggy.PluginManager, hook: str) -> list[tuple[Origin, Any]]:
    """Call one registration hook plugin by plugin, in load order: ``(origin, item)`` pairs."""
    found = []
    for impl in getattr(pm.hook, hook).get_hookimpls():
        origin = _origin(pm, impl.plugin)
        items = impl.function()
        if not isinstance(items, (list, tuple)):
            raise PluginError(f"{hook} of {origin} returned {type(items).__name__}; expected a list")
        found += [(origin, item) for item in items]
    return found


def _add(table: dict[str, Any], origins: dict[str, Origin], name: str, item: Any, origin: Origin, kind: str) -> None:
    if name in table:
        raise PluginError(f"{kind} '{name}' is provided by {origins[name]} and by {origin}")
    table[name] = item
    origins[name] = origin


def _qualified(cls: object) -> str:
    return f"{getattr(cls, '__module__', '?')}.{getattr(cls, '__qualname__', repr(cls))}"


def _unimplemented(cls: type, base: type, methods: tuple[str, ...]) -> list[str]:
    """``it does not implement ...`` for the ``methods`` of ``base`` that ``cls`` leaves abstract."""
    missing = [m for m in methods if getattr(cls, m) is getattr(base, m)]
    return [f"it does not implement {', '.join(missing)}"] if missing else []


def _not_a_subclass(cls: object, base: type) -> list[str]:
    """``it is not a subclass of ...`` unless ``cls`` is a proper subclass of ``base``."""
    if isinstance(cls, type) and issubclass(cls, base) and cls is not base:
        return []
    return [f"it is not a subclass of {base.__module__}.{base.__qualname__}"]


def _instrument_problems(cls: object) -> list[str]:
    """What ``cls`` lacks to be an instrument (empty if nothing)."""
    if _not_a_subclass(cls, Instrument):
        return _not_a_subclass(cls, Instrument)
    problems = []
    if not (isinstance(cls.name, str) and cls.name.isidentifier() and cls.name == cls.name.lower()):
        problems.append(f"'name' must be a lower-case identifier, got {cls.name!r}")
    size = cls.reading_size
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        problems.append(f"'reading_size' must be a whole number >= 1, got {size!r}")
    columns = cls.columns
    if not (isinstance(columns, tuple) and all(isinstance(c, str) and c.isidentifier() and c != "sample" for c in columns)):
        problems.append(f"'columns' must be a tuple of identifiers other than 'sample', got {columns!r}")
    elif len(set(columns)) != len(columns) or len(columns) != size:
        problems.append(f"'columns' must be {size!r} distinct names (one per reading value), got {columns!r}")
    span = cls.measuring_range
    if span is not None and (isinstance(span, bool) or not isinstance(span, (int, float)) or not span > 0):
        problems.append(f"'measuring_range' must be None or a positive number (SI), got {span!r}")
    if not (isinstance(cls.options, tuple) and all(isinstance(o, Option) for o in cls.options)):
        problems.append(f"'options' must be a tuple of kincal.plugin.instrument.Option, got {cls.options!r}")
    return problems + _unimplemented(cls, Instrument, INSTRUMENT_METHODS)


def _basis_problems(cls: object) -> list[str]:
    """What ``cls`` lacks to be an error-function basis (empty if nothing)."""
    if _not_a_subclass(cls, ErrorFunctionBasis):
        return _not_a_subclass(cls, ErrorFunctionBasis)
    problems = []
    if not (isinstance(cls.name, str) and cls.name.isidentifier()):
        problems.append(f"'name' must be an identifier, got {cls.name!r}")
    if not (isinstance(cls.options, tuple) and all(isinstance(o, str) for o in cls.options)):
        problems.append(f"'options' must be a tuple of key names, got {cls.options!r}")
    return problems + _unimplemented(cls, ErrorFunctionBasis, BASIS_METHODS)
