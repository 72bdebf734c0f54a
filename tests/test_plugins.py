"""The plugin manager: loading, validation, registry, the hook reference in docs/plugins.md."""

from __future__ import annotations

import importlib
import inspect
import re
import shutil
import sys
import textwrap
import warnings
from collections.abc import Iterator
from pathlib import Path

import pluggy
import pytest

import kincal.plugin
from kincal.instruments.ballbar import Ballbar

from kincal.errors import PluginError, UnknownNameError
from kincal.plugin import hookspecs
from kincal.plugin.manager import (
    BUILTIN_PLUGINS,
    DISABLE_AUTOLOAD_ENV,
    build_plugin_manager,
    default_registry,
    describe_plugins,
    load_registry,
)

ROOT = Path(__file__).resolve().parent.parent
DIAL_GAUGE = ROOT / "docs" / "examples" / "dial_gauge.py"
PLUGINS_GUIDE = ROOT / "docs" / "plugins.md"
BUILTIN_INSTRUMENTS = ["ballbar", "laser_interferometer", "laser_tracker", "motion_capture", "motion_capture_pose", "r_test", "sphere_probe", "touch_probe"]


def plugin_file(folder: Path, name: str, body: str) -> Path:
    path = folder / f"{name}.py"
    path.write_text("from kincal.plugin import hookimpl\n" + textwrap.dedent(body))
    return path


@pytest.fixture
def installed_dial_gauge(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The example installed as a distribution with an entry point in the ``kincal`` group."""
    site = tmp_path / "site"
    info = site / "kincal_dial_gauge-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: kincal-dial-gauge\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[kincal]\ndial_gauge = dial_gauge_mod\n")
    shutil.copy(DIAL_GAUGE, site / "dial_gauge_mod.py")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(DISABLE_AUTOLOAD_ENV, raising=False)
    yield site
    sys.modules.pop("dial_gauge_mod", None)


def test_builtins_are_registered() -> None:
    registry = load_registry(build_plugin_manager(autoload=False))
    assert sorted(registry.instruments) == BUILTIN_INSTRUMENTS
    assert sorted(registry.bases) == ["fourier", "polynomial"]
    assert registry.machine_dirs == [(ROOT / "machines").resolve()]
    assert registry.instrument("ballbar") is Ballbar
    assert registry.instrument_origins["ballbar"].plugin == "kincal.instruments.ballbar"


def test_default_registry_is_built_once() -> None:
    assert default_registry() is default_registry()
    assert sorted(default_registry().instruments)[: len(BUILTIN_INSTRUMENTS)] == BUILTIN_INSTRUMENTS


def test_unknown_instrument_lists_the_available_ones() -> None:
    registry = load_registry(build_plugin_manager(autoload=False))
    with pytest.raises(
        UnknownNameError,
        match=r"^exp\.yaml:instruments\[0\]\.type: unknown instrument 'tracker' \(did you mean 'laser_tracker'\?\); available: ballbar, laser_interferometer, laser_tracker, motion_capture, motion_capture_pose, r_test, sphere_probe, touch_probe$",
    ):
        registry.instrument("tracker", "exp.yaml:instruments[0].type")
    with pytest.raises(UnknownNameError, match=r"^m\.yaml:error_functions\[0\]\.basis: unknown basis 'spline'; available: fourier, polynomial$"):
        registry.basis("spline", "m.yaml:error_functions[0].basis")


def test_misspelt_hook_is_an_error(tmp_path: Path) -> None:
    path = plugin_file(tmp_path, "typo", """
        @hookimpl
        def kincal_instrument():
            return []
    """)
    with pytest.raises(
        PluginError,
        match=rf"^{re.escape(str(path))}: unknown hook 'kincal_instrument' in plugin '{re.escape(str(path))}'; "
        r"hooks: kincal_error_function_bases, kincal_instruments, kincal_machine_dirs$",
    ):
        build_plugin_manager(autoload=False, plugin_paths=[path])


def test_unmarked_hook_is_an_error(tmp_path: Path) -> None:
    path = plugin_file(tmp_path, "unmarked", """
        def kincal_instruments():
            return []
    """)
    message = r"function 'kincal_instruments' of plugin '.*unmarked\.py' is not marked as a hook; decorate it with @hookimpl"
    with pytest.raises(PluginError, match=message):
        build_plugin_manager(autoload=False, plugin_paths=[path])


def test_hook_with_wrong_arguments_is_an_error(tmp_path: Path) -> None:
    path = plugin_file(tmp_path, "arguments", """
        @hookimpl
        def kincal_instruments(machine):
            return []
    """)
    message = (
        r"^.*arguments\.py: hook 'kincal_instruments' of plugin '.*arguments\.py' takes machine, "
        r"which its spec does not have; the spec is kincal_instruments\(\)$"
    )
    with pytest.raises(PluginError, match=message):
        build_plugin_manager(autoload=False, plugin_paths=[path])


def test_broken_plugin_file_and_missing_path(tmp_path: Path) -> None:
    path = plugin_file(tmp_path, "broken", "def f(:\n")
    with pytest.raises(PluginError, match=rf"^{re.escape(str(path))}:2: cannot import plugin file: SyntaxError"):
        build_plugin_manager(autoload=False, plugin_paths=[path])
    missing = tmp_path / "nowhere"
    message = rf"^{re.escape(str(missing))}: no such plugin file or folder; expected a \.py file or a folder of \.py files$"
    with pytest.raises(PluginError, match=message):
        build_plugin_manager(autoload=False, plugin_paths=[missing])


def test_duplicate_instrument_names_both_owners(tmp_path: Path) -> None:
    path = plugin_file(tmp_path, "second_ballbar", """
        from kincal.instruments.ballbar import Ballbar

        class OtherBallbar(Ballbar):
            pass

        @hookimpl
        def kincal_instruments():
            return [OtherBallbar]
    """)
    pm = build_plugin_manager(autoload=False, plugin_paths=[path])
    with pytest.raises(
        PluginError,
        match=r"^instrument 'ballbar' is provided by plugin 'kincal\.instruments\.ballbar' \(built-in .*ballbar\.py\) "
        rf"and by plugin '{re.escape(str(path))}' \(file {re.escape(str(path))}\)$",
    ):
        load_registry(pm)


def test_duplicate_plugin_files_in_one_folder(tmp_path: Path) -> None:
    for name in ("one", "two"):
        plugin_file(tmp_path, name, """
            from kincal.instruments.ballbar import Ballbar

            class Bar(Ballbar):
                name = "bar"

            @hookimpl
            def kincal_instruments():
                return [Bar]
        """)
    pm = build_plugin_manager(autoload=False, plugin_paths=[tmp_path])
    with pytest.raises(PluginError, match=r"^instrument 'bar' is provided by plugin '.*one\.py' .* and by plugin '.*two\.py'"):
        load_registry(pm)


CONTRACT_BREAKERS = [
    ("class Thing:\n    name = 'thing'", r"it is not a subclass of kincal\.plugin\.instrument\.Instrument"),
    (
        "class Thing(Instrument):\n    reading_size = 1\n    columns = ('a',)\n" + "".join(
            f"    def {m}(self, *a):\n        pass\n" for m in ("error_sources", "parse_setup", "trajectory", "equation", "noise")
        ),
        r"'name' must be a lower-case identifier, got ''",
    ),
    (
        "class Thing(Instrument):\n    name = 'thing'\n    reading_size = '1'\n    columns = ('a',)",
        r"'reading_size' must be a whole number >= 1, got '1'",
    ),
    (
        "class Thing(Instrument):\n    name = 'thing'\n    reading_size = 2\n    columns = ('a',)",
        r"'columns' must be 2 distinct names \(one per reading value\), got \('a',\)",
    ),
    (
        "class Thing(Instrument):\n    name = 'thing'\n    reading_size = 1\n    columns = ('sample',)",
        r"'columns' must be a tuple of identifiers other than 'sample'",
    ),
    (
        "class Thing(Instrument):\n    name = 'thing'\n    reading_size = 1\n    columns = ('a',)\n    measuring_range = -1.0",
        r"'measuring_range' must be None or a positive number \(SI\), got -1\.0",
    ),
    (
        "class Thing(Instrument):\n    name = 'thing'\n    reading_size = 1\n    columns = ('a',)\n    def noise(self, s, r):\n        pass",
        r"it does not implement error_sources, parse_setup, trajectory, equation$",
    ),
]


@pytest.mark.parametrize(("body", "message"), CONTRACT_BREAKERS)
def test_instrument_contract_is_checked(tmp_path: Path, body: str, message: str) -> None:
    path = plugin_file(tmp_path, "breaker", "from kincal.plugin.instrument import Instrument\n" + body + """

@hookimpl
def kincal_instruments():
    return [Thing]
""")
    pm = build_plugin_manager(autoload=False, plugin_paths=[path])
    expected = r"^instrument class kincal_plugin_file_breaker_\w+\.Thing of plugin '.*breaker\.py' \(file .*\) breaks the instrument contract: "
    with pytest.raises(PluginError, match=expected + ".*" + message):
        load_registry(pm)


def test_basis_contract_and_hook_results_are_checked(tmp_path: Path) -> None:
    path = plugin_file(tmp_path, "badbasis", """
        from kincal.model.basis import ErrorFunctionBasis

        class Spline(ErrorFunctionBasis):
            name = "spline"

        @hookimpl
        def kincal_error_function_bases():
            return [Spline]
    """)
    message = r"basis class .*Spline of plugin .* breaks the basis contract: it does not implement suffixes, functions, coefficient_scale$"
    with pytest.raises(PluginError, match=message):
        load_registry(build_plugin_manager(autoload=False, plugin_paths=[path]))
    path = plugin_file(tmp_path, "notalist", """
        @hookimpl
        def kincal_instruments():
            return "ballbar"
    """)
    with pytest.raises(PluginError, match=r"^kincal_instruments of plugin '.*notalist\.py' \(file .*\) returned str; expected a list$"):
        load_registry(build_plugin_manager(autoload=False, plugin_paths=[path]))
    path = plugin_file(tmp_path, "nofolder", f"""
        from pathlib import Path

        @hookimpl
        def kincal_machine_dirs():
            return [Path({str(tmp_path / "absent")!r})]
    """)
    with pytest.raises(PluginError, match=r"^machine folder .*absent of plugin '.*nofolder\.py' \(file .*\) does not exist$"):
        load_registry(build_plugin_manager(autoload=False, plugin_paths=[path]))


def test_dial_gauge_example_loads_from_a_path() -> None:
    pm = build_plugin_manager(autoload=False, plugin_paths=[DIAL_GAUGE])
    registry = load_registry(pm)
    assert sorted(registry.instruments) == sorted([*BUILTIN_INSTRUMENTS, "dial_gauge"])
    assert registry.instrument_origins["dial_gauge"].location == f"file {DIAL_GAUGE}"
    gauge = registry.instrument("dial_gauge")({}, "e")
    setup = gauge.parse_setup(
        {"label": "z", "plane_point": [0, 0, -1.2], "plane_normal": [0, 0, 1], "sphere": [0, 0, -0.05],
         "sphere_radius": "5 mm", "points": [[0, 0, -1.145], [0.1, 0, -1.144]]},
        "e",
    )
    readings = gauge.evaluate(setup, gauge.trajectory(setup), [2e-6])
    assert readings.ravel().tolist() == pytest.approx([2e-6, 1.002e-3], abs=1e-15)
    text = describe_plugins(pm, registry)
    assert f"{DIAL_GAUGE}  (file {DIAL_GAUGE})\n  instruments: dial_gauge" in text


def test_dial_gauge_example_loads_through_an_entry_point(installed_dial_gauge: Path) -> None:
    pm = build_plugin_manager()
    registry = load_registry(pm)
    assert registry.instrument("dial_gauge").__module__ == "dial_gauge_mod"
    assert registry.instrument_origins["dial_gauge"].plugin == "dial_gauge"
    assert "dial_gauge  (entry point of kincal-dial-gauge 0.1)\n  instruments: dial_gauge" in describe_plugins(pm, registry)


def test_autoload_can_be_switched_off(installed_dial_gauge: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert "dial_gauge" not in load_registry(build_plugin_manager(autoload=False)).instruments
    monkeypatch.setenv(DISABLE_AUTOLOAD_ENV, "1")
    assert "dial_gauge" not in load_registry(build_plugin_manager()).instruments
    assert "dial_gauge" in load_registry(build_plugin_manager(autoload=True)).instruments


def test_a_failing_installed_plugin_is_one_error(installed_dial_gauge: Path) -> None:
    (installed_dial_gauge / "dial_gauge_mod.py").write_text("import no_such_module_for_kincal\n")
    with pytest.raises(PluginError, match=rf"failed to load: ModuleNotFoundError: .*; set {DISABLE_AUTOLOAD_ENV}=1 to skip installed plugins$"):
        build_plugin_manager()


def test_describe_plugins_lists_builtins() -> None:
    pm = build_plugin_manager(autoload=False)
    text = describe_plugins(pm, load_registry(pm))
    for module in BUILTIN_PLUGINS:
        assert re.search(rf"^{re.escape(module)}  \(built-in .*\.py\)$", text, re.MULTILINE)
    assert "  instruments: ballbar\n" in text
    assert "  bases: polynomial, fourier\n" in text


def hookspec_signatures() -> list[str]:
    """``name(args) -> return`` of every hook spec, as written in kincal/plugin/hookspecs.py."""
    found = []
    for name, function in inspect.getmembers(hookspecs, inspect.isfunction):
        if hasattr(function, f"{hookspecs.PROJECT}_spec"):
            arguments = ", ".join(f"{a}: {t}" for a, t in function.__annotations__.items() if a != "return")
            found.append(f"{name}({arguments}) -> {function.__annotations__['return']}")
    return found


def test_every_hook_is_documented_with_its_signature() -> None:
    guide = PLUGINS_GUIDE.read_text()
    signatures = hookspec_signatures()
    assert len(signatures) >= 3
    for signature in signatures:
        assert f"`{signature}`" in guide, f"docs/plugins.md does not document {signature}"


def test_plugin_manager_is_built_per_call() -> None:
    first, second = build_plugin_manager(autoload=False), build_plugin_manager(autoload=False)
    assert isinstance(first, pluggy.PluginManager) and first is not second


def guide_imports() -> list[str]:
    """Every ``from kincal... import ...`` statement in the code of docs/plugins.md (a bracketed one joined)."""
    text = PLUGINS_GUIDE.read_text()
    return [" ".join(m.group(0).split()) for m in re.finditer(r"^from kincal[\w.]* import (\([^)]*\)|[^\n]*)", text, re.MULTILINE)]


def test_every_import_in_the_plugin_guide_works() -> None:
    statements = guide_imports()
    assert "from kincal.plugin import BlockReader, Instrument, Option, Parameter, Setup, hookimpl, key_path, translation_poses" in statements
    for statement in statements:
        exec(statement, {})  # noqa: S102 - the guide's own import lines
    # and every name the guide shows as kincal.plugin's, in backticks
    named = {n for n in re.findall(r"`kincal\.plugin\.(\w+)`", PLUGINS_GUIDE.read_text()) if n != "__all__" and not (ROOT / "kincal" / "plugin" / f"{n}.py").is_file()}
    assert named <= set(kincal.plugin.__all__), sorted(named - set(kincal.plugin.__all__))


def test_the_plugin_api_is_one_import_face() -> None:
    assert kincal.plugin.__all__ == sorted(kincal.plugin.__all__)
    for name in kincal.plugin.__all__:
        assert getattr(kincal.plugin, name) is not None, name
    assert kincal.plugin.hookimpl is hookspecs.hookimpl
    assert kincal.plugin.Instrument is Ballbar.__mro__[1]
    with pytest.raises(AttributeError, match="^module 'kincal.plugin' has no attribute 'Instrumnet'$"):
        kincal.plugin.Instrumnet  # noqa: B018
    # what the bundled instruments and plugins use is all there
    for folder in ("instruments", "plugins"):
        for path in sorted((ROOT / folder).glob("*.py")):
            for names in re.findall(r"^from kincal\.plugin import \(?([^)]*?)\)?$", path.read_text(), re.MULTILINE | re.DOTALL):
                assert {n.strip() for n in names.split(",") if n.strip()} <= set(kincal.plugin.__all__), path


@pytest.mark.parametrize(
    ("old", "new", "names"),
    [
        ("kincal.instrument", "kincal.plugin.instrument", ("Instrument", "Setup", "Option", "BlockReader", "key_path", "translation_poses", "perpendicular_axes")),
        ("kincal.hookspecs", "kincal.plugin.hookspecs", ("hookimpl", "hookspec", "kincal_instruments")),
        ("kincal.parameters", "kincal.model.parameters", ("Parameter", "component_kind")),
        ("kincal.plugin_manager", "kincal.plugin.manager", ("build_plugin_manager", "load_registry", "default_registry", "Registry")),
    ],
)
def test_the_0_1_module_paths_still_import_with_a_deprecation_warning(old: str, new: str, names: tuple[str, ...], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match=rf"^{re.escape(old)} is deprecated and will be removed in kincal 0\.3; import from kincal\.plugin instead \(from kincal\.plugin import .+\)$"):
        module = importlib.import_module(old)
    for name in names:
        assert getattr(module, name) is getattr(importlib.import_module(new), name), name


def test_a_0_1_plugin_still_loads(tmp_path: Path) -> None:
    """A third-party instrument written against 0.1's module paths: it warns, and it works."""
    path = tmp_path / "old_gauge.py"
    path.write_text(DIAL_GAUGE.read_text().replace(
        "from kincal.plugin import BlockReader, ConfigError, Instrument, Option, Parameter, Setup, hookimpl, key_path, translation_poses",
        "from kincal.errors import ConfigError\nfrom kincal.hookspecs import hookimpl\n"
        "from kincal.instrument import BlockReader, Instrument, Option, Setup, key_path, translation_poses\nfrom kincal.parameters import Parameter",
    ))
    assert "from kincal.instrument import" in path.read_text()
    for old in ("kincal.instrument", "kincal.hookspecs", "kincal.parameters"):
        sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        registry = load_registry(build_plugin_manager(autoload=False, plugin_paths=[path]))
    assert "dial_gauge" in registry.instruments
    assert sorted(str(w.message).split(" is deprecated")[0] for w in caught if w.category is DeprecationWarning) == [
        "kincal.hookspecs", "kincal.instrument", "kincal.parameters"]
    assert {Path(w.filename).name for w in caught} == {"old_gauge.py"}  # the warning points at the plugin's own import
