"""Write the API reference, ``docs/api.md``, from the docstrings: ``python docs/make_api.py > docs/api.md``.

Every name of ``kincal.__all__`` (functions, classes, exceptions) and what a plugin author uses
(docs/plugins.md: the instrument contract, the hooks, the error-function basis, the helpers),
each with its signature (``inspect``) and its docstring; for a class, its public methods and
properties with theirs. ``tests/test_api.py`` checks that the page is this script's output and
names every public name.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import kincal  # noqa: E402

PLUGIN_API = {
    "kincal.plugin": (
        "Instrument", "Setup", "Option", "BlockReader", "key_path", "translation_poses", "perpendicular_axes", "hookimpl",
        "ErrorFunctionBasis", "register_target", "JointMeasurements",
    ),
    "kincal.plugin.hookspecs": ("kincal_instruments", "kincal_error_function_bases", "kincal_machine_dirs"),
}
"""What docs/plugins.md refers to a plugin author to: the plugin API's face (``kincal.plugin``) and the hooks."""
SERIAL_API = {
    "kincal.serial.frames": ("read_frames", "strip_frames"),
    "kincal.serial.outputs": ("write_outputs",),
}
"""Serial helpers the serial guide (docs/serial-calibration.md) names."""


def _annotation(value: Any) -> str:
    if value is inspect.Parameter.empty:
        return ""
    return value if isinstance(value, str) else inspect.formatannotation(value)


def _default(value: Any) -> str:
    if value is dataclasses.MISSING:
        return ""
    text = repr(value)
    return text if " at 0x" not in text else type(value).__name__ + "(...)"


def signature(obj: Any, name: str, method: bool = False) -> str:
    """``name(parameters) -> return`` with the annotations as written in the source (a method's ``self`` left out)."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return name
    parts, star = [], False
    previous = None
    for parameter in sig.parameters.values():
        if parameter.kind is inspect.Parameter.KEYWORD_ONLY and not star and previous is not inspect.Parameter.VAR_POSITIONAL:
            parts.append("*")
            star = True
        text = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}.get(parameter.kind, "") + parameter.name
        annotation = _annotation(parameter.annotation)
        if annotation:
            text += f": {annotation}"
        if parameter.default is not inspect.Parameter.empty:
            text += f" = {_default(parameter.default)}" if annotation else f"={_default(parameter.default)}"
        if not (parameter.name in ("self", "cls") and not parts and method):
            parts.append(text)
        previous = parameter.kind
    returns = _annotation(sig.return_annotation)
    return f"{name}({', '.join(parts)})" + (f" -> {returns}" if returns and not inspect.isclass(obj) else "")


def _doc(obj: Any) -> str:
    return inspect.cleandoc(obj.__doc__) if obj.__doc__ else "(no docstring)"


def _first_paragraph(obj: Any) -> str:
    return " ".join(inspect.cleandoc(obj.__doc__).split("\n\n")[0].split()) if obj.__doc__ else ""


def _item(text: str, doc: str) -> str:
    return f"- {text}: {doc}" if doc else f"- {text}"


def _block(text: str) -> list[str]:
    return ["```text", *text.splitlines(), "```", ""]


def members(cls: type) -> list[str]:
    """The public methods and properties a class defines, then those it inherits from kincal's classes (not ``object``'s)."""
    own = dict(cls.__dict__)
    inherited = {name: value for base in cls.__mro__[1:] if base.__module__.startswith("kincal.")
                 for name, value in base.__dict__.items() if name not in own}
    lines = []
    for name, value in {**own, **inherited}.items():
        if name.startswith("_"):
            continue
        if isinstance(value, property):
            lines.append(_item(f"`.{name}` (property)", _first_paragraph(value)))
        elif isinstance(value, (staticmethod, classmethod)):
            lines.append(_item(f"`.{signature(value.__func__, name, method=True)}`", _first_paragraph(value.__func__)))
        elif inspect.isfunction(value):
            lines.append(_item(f"`.{signature(value, name, method=True)}`", _first_paragraph(value)))
    return lines


def entry(obj: Any, qualified: str) -> list[str]:
    """One name's section: heading, signature, docstring, members."""
    if not (inspect.isclass(obj) or inspect.isroutine(obj)):
        kind = type(obj)
        return [f"### `{qualified}`", "", f"an instance of `{kind.__module__.split('.')[0]}.{kind.__qualname__}`", ""]
    kind = "exception" if inspect.isclass(obj) and issubclass(obj, BaseException) else "class" if inspect.isclass(obj) else "function"
    lines = [f"### `{qualified}`", "", f"{kind}, defined in `{obj.__module__}`", "", "```python", signature(obj, qualified), "```", ""]
    if kind == "exception":
        return lines + [_first_paragraph(obj), ""]
    lines += _block(_doc(obj))
    if kind == "class":
        methods = members(obj)
        if methods:
            lines += ["Methods and properties:", "", *methods, ""]
    return lines


def _category(obj: Any) -> int:
    """0 classes, 1 functions, 2 exceptions: the order of the page."""
    return 2 if inspect.isclass(obj) and issubclass(obj, BaseException) else 0 if inspect.isclass(obj) else 1


def _anchor(qualified: str, seen: dict[str, int]) -> str:
    """The anchor GitHub gives the heading ``### `qualified` ``: lower case, dots dropped, ``-1`` on a repeat."""
    base = qualified.lower().replace(".", "")
    count = seen.get(base, 0)
    seen[base] = count + 1
    return base if count == 0 else f"{base}-{count}"


def api_page() -> str:
    """The text of docs/api.md."""
    names = sorted(kincal.__all__, key=lambda n: (_category(getattr(kincal, n)), n.lower()))
    anchors: dict[str, int] = {}
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings by `python docs/make_api.py > docs/api.md`; do not edit by hand",
        "(`tests/test_api.py` fails when the page is not the script's output). Units are SI (m, rad) unless said.",
        "The guides: [serial-calibration.md](serial-calibration.md#python) (`kincal.calibrate` from files or arrays),",
        "[experiment-format.md](experiment-format.md) (`kincal.load_experiment`, `kincal.identify`),",
        "[plugins.md](plugins.md) (writing an instrument or an error-function basis).",
        "",
        "## `kincal`: the public API (`kincal.__all__`)",
        "",
        "Every name here is importable as `from kincal import NAME`; everything else may change.",
        "",
        *(f"- [`{n}`](#{_anchor(f'kincal.{n}', anchors)})" for n in names),
        "",
    ]
    for name in names:
        lines += entry(getattr(kincal, name), f"kincal.{name}")
    for title, groups in (("For plugin authors ([plugins.md](plugins.md))", PLUGIN_API), ("Serial helpers", SERIAL_API)):
        lines += [f"## {title}", ""]
        for module_name, attributes in groups.items():
            module = importlib.import_module(module_name)
            for attribute in attributes:
                lines += entry(getattr(module, attribute), f"{module_name}.{attribute}")
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    sys.stdout.write(api_page())
