"""The wheel carries every package, and the bundled machines and plugins with it."""

from __future__ import annotations

import tomllib

from conftest import REPO


def test_every_python_package_is_listed_in_pyproject():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    mapped = {name: REPO / folder for name, folder in config["package-dir"].items()}
    found = {"kincal." + ".".join(p.parent.relative_to(REPO / "kincal").parts) for p in (REPO / "kincal").rglob("__init__.py")}
    found = {name.rstrip(".") for name in found}
    for name, folder in mapped.items():
        assert (folder / "__init__.py").is_file(), name
        found.add(name)
    assert found == listed


def test_machine_files_are_package_data():
    patterns = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["kincal.machines"]
    suffixes = {p.rsplit(".", 1)[-1] for p in patterns}
    shipped = {p.suffix.lstrip(".") for p in (REPO / "machines").rglob("*") if p.is_file() and p.suffix != ".py"}
    assert shipped <= suffixes


def test_every_public_name_resolves():
    import kincal

    for name in kincal.__all__:
        assert getattr(kincal, name) is not None, name
