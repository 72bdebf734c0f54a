"""The package layout of docs/architecture.md: no module imports from a package above its own.

The order, lowest first: ``errors`` (the module ``kincal/errors.py``), ``files``, ``model``,
``plugin``, ``identification``, ``compensation``, ``report``, ``serial``, ``commands``. A module
imports only from its own package or a lower one. The plugin folders (``instruments/``,
``plugins/``, shipped as ``kincal.instruments`` and ``kincal.plugins``) are written against
the plugin API only (``from kincal.plugin import ...``, the one import face of docs/plugins.md);
of the core, only ``commands`` imports them. Imports are read with ``ast``, so those inside
functions count too. The 0.1 paths kept as deprecated aliases (``kincal/instrument.py``, ...)
sit at the root and import only the module they stand for.

``import kincal`` (the package root, the public API) is allowed only to read
``kincal.__version__``: the root is imported before any of its modules, so that adds no
dependency, while any other name of it may import the top of the stack.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest import REPO

LAYERS = ("errors", "files", "model", "plugin", "identification", "planning", "compensation", "report", "serial", "commands")
PLUGIN_FOLDERS = {"instruments": "instruments", "plugins": "plugins"}
"""Source folder -> the sub-package of ``kincal`` it is installed as."""
PLUGIN_MAY_IMPORT = {"kincal.plugin"}
"""What a plugin folder may import: the plugin API's face, not the modules behind it."""
DEPRECATED_ALIASES = {
    "instrument": "kincal.plugin.instrument",
    "hookspecs": "kincal.plugin.hookspecs",
    "parameters": "kincal.model.parameters",
    "plugin_manager": "kincal.plugin.manager",
}
"""The 0.1 module paths kept for one minor version (``kincal/NAME.py``) -> the module each aliases."""
ROOT_NAMES = {"__version__"}
"""What a module may read from ``import kincal``."""


def root_names(path: Path) -> set[str]:
    """The names a module reads from the package root: ``kincal.NAME`` and ``from kincal import NAME``."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "kincal":
            names.add(node.attr)
        elif isinstance(node, ast.ImportFrom) and node.module == "kincal" and not node.level:
            names.update(alias.name for alias in node.names)
    return names


def imported_modules(path: Path, package: str) -> set[str]:
    """Every ``kincal`` module ``path`` imports (absolute names; ``package`` resolves relative imports)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                found.add(".".join([*base, node.module] if node.module else base))
            elif node.module:
                found.add(node.module)
    return {name for name in found if name == "kincal" or name.startswith("kincal.")}


def target_of(module: str) -> str:
    """The layer (or plugin folder, or ``kincal`` for the package root) a module name belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "kincal"


def core_modules() -> list[tuple[str, str, set[str]]]:
    """(path relative to the repository, layer, imported kincal modules) of every module under ``kincal/`` but its root."""
    out = []
    for path in sorted((REPO / "kincal").rglob("*.py")):
        parts = path.relative_to(REPO / "kincal").with_suffix("").parts
        if parts in (("__init__",), ("__main__",)):
            continue  # the public API and ``python -m kincal``: they may import from every layer
        if len(parts) == 1 and parts[0] in DEPRECATED_ALIASES:
            continue  # a deprecated 0.1 path (test_deprecated_aliases_import_only_their_module)
        layer = parts[0]
        package = ".".join(["kincal", *parts[:-1]]) if len(parts) > 1 else "kincal"
        out.append((path.relative_to(REPO).as_posix(), layer, imported_modules(path, package)))
    return out


def test_every_core_module_is_in_a_layer() -> None:
    layers = {layer for _, layer, _ in core_modules()}
    assert layers == set(LAYERS), f"packages not in the documented order: {sorted(layers - set(LAYERS))}"


def test_no_import_runs_upward() -> None:
    upward = []
    for path, layer, modules in core_modules():
        for module in sorted(modules):
            target = target_of(module)
            if target == "kincal":
                extra = root_names(REPO / path) - ROOT_NAMES
                if extra:
                    upward.append(f"{path} ({layer}) reads {', '.join(sorted(extra))} from the package root kincal")
            elif target in PLUGIN_FOLDERS.values():
                if layer != "commands":
                    upward.append(f"{path} ({layer}) imports {module}, a plugin")
            elif target not in LAYERS or LAYERS.index(target) > LAYERS.index(layer):
                upward.append(f"{path} ({layer}) imports {module} ({target})")
    assert not upward, "imports that run upward (docs/architecture.md):\n" + "\n".join(upward)


@pytest.mark.parametrize("folder", sorted(PLUGIN_FOLDERS))
def test_plugins_use_the_plugin_api_only(folder: str) -> None:
    wrong = []
    for path in sorted((REPO / folder).glob("*.py")):
        for module in sorted(imported_modules(path, f"kincal.{PLUGIN_FOLDERS[folder]}")):
            if module not in PLUGIN_MAY_IMPORT:
                wrong.append(f"{path.relative_to(REPO).as_posix()} imports {module}")
    assert not wrong, "a plugin imports from kincal.plugin only (docs/plugins.md):\n" + "\n".join(wrong)


def test_deprecated_aliases_import_only_their_module() -> None:
    for name, target in DEPRECATED_ALIASES.items():
        assert imported_modules(REPO / "kincal" / f"{name}.py", "kincal") == {target}, name
