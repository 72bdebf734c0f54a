"""The plugin contract: every hook declared once, the plugin manager and its validated registry, the
instrument contract, and helpers for instrument authors (closed-form registration).

This package is the one import face of a plugin author (``docs/plugins.md``)::

    from kincal.plugin import BlockReader, Instrument, Option, Parameter, Setup, hookimpl

Every name of :data:`__all__` is stable for a minor version; the modules under it
(``kincal.plugin.instrument``, ``kincal.plugin.hookspecs``, ...) may move. Each name is imported
on first use (:func:`__getattr__` over :data:`_LAZY`), so ``from kincal.plugin import hookimpl``
loads pluggy only. The 0.1 paths ``kincal.instrument``, ``kincal.hookspecs``,
``kincal.parameters`` and ``kincal.plugin_manager`` still import, with a ``DeprecationWarning``
naming this package, until 0.3.

Imports :mod:`kincal.model` and :mod:`kincal.files`.
"""

from __future__ import annotations

import importlib

_LAZY = {
    # the instrument contract
    "Instrument": "kincal.plugin.instrument",
    "Setup": "kincal.plugin.instrument",
    "SetupT": "kincal.plugin.instrument",
    "Option": "kincal.plugin.instrument",
    "perpendicular_axes": "kincal.plugin.instrument",
    "translation_poses": "kincal.plugin.instrument",
    # reading a set-up block
    "BlockReader": "kincal.files.yaml_block",
    "key_path": "kincal.files.yaml_block",
    # hooks
    "hookimpl": "kincal.plugin.hookspecs",
    "hookspec": "kincal.plugin.hookspecs",
    # what an instrument or a basis returns or reads
    "Parameter": "kincal.model.parameters",
    "ErrorFunctionBasis": "kincal.model.basis",
    "JointMeasurements": "kincal.files.joint_csv",
    "register_target": "kincal.plugin.registration",
    # a sphere on the table read from the spindle (R-test, sphere probe)
    "SphereInstrument": "kincal.plugin.sphere_setup",
    "SphereSetup": "kincal.plugin.sphere_setup",
    "parse_sphere_setup": "kincal.plugin.sphere_setup",
    "sphere_offset": "kincal.plugin.sphere_setup",
    "sphere_poses": "kincal.plugin.sphere_setup",
    # rotations for measurement equations (CasADi and numpy)
    "rot_x": "kincal.model.spatial",
    "rot_y": "kincal.model.spatial",
    "rot_z": "kincal.model.spatial",
    "rpy_matrix": "kincal.model.spatial",
    "vee_antisymmetric": "kincal.model.spatial",
    # the errors a plugin raises, and the value formatting of their messages
    "ConfigError": "kincal.errors",
    "KincalError": "kincal.errors",
    "MeasurementFileError": "kincal.errors",
    "PluginError": "kincal.errors",
    "UnitError": "kincal.errors",
    "shown": "kincal.errors",
    # the plugin manager
    "Origin": "kincal.plugin.manager",
    "Registry": "kincal.plugin.manager",
    "build_plugin_manager": "kincal.plugin.manager",
    "default_registry": "kincal.plugin.manager",
    "describe_plugins": "kincal.plugin.manager",
    "load_machine": "kincal.plugin.manager",
    "load_registry": "kincal.plugin.manager",
}
"""Every name of the plugin API and the module that defines it."""

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> object:
    """Import a name of the plugin API on first use and keep it as a package global."""
    if name not in _LAZY:
        raise AttributeError(f"module 'kincal.plugin' has no attribute '{name}'")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The package's own globals and every name of the plugin API, imported or not."""
    return sorted({*globals(), *_LAZY})
