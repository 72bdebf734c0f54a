"""Fuzz: mutated bundled files through the loaders and the command line; only KincalErrors may escape.

Hypothesis mutates the bundled machine YAMLs, URDFs, experiments and CSV files — a key deleted or
retyped, NaN, infinities, huge and tiny numbers, long strings, truncation, random bytes, other
encodings, a line written twice, a link renamed — and feeds them to the loaders
(:func:`kincal.plugin.manager.load_machine`, :func:`kincal.identification.experiment.load_experiment`,
the CSV readers) and to :func:`kincal.commands.cli.main` in this process. Each example must end
in a result or a :class:`~kincal.errors.KincalError` with a one-line message; through the CLI,
exit 0, or exit 2 with exactly one ``kincal: error:`` line and no output folder written.

``HYPOTHESIS_PROFILE=ci`` runs about 400 examples; ``python benchmarks/fuzz.py`` runs 10,000
(the ``fuzz`` profile of ``conftest.py``) and, instead of stopping at the first bug, records
every example's outcome (``KINCAL_FUZZ_REPORT``) and summarises the bugs by the line that raised.
"""

from __future__ import annotations

import base64
import copy
import io
import json
import math
import os
import signal
import traceback
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import MACHINES, REPO
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from kincal.commands.cli import main
from kincal.errors import KincalError, one_line

TSAI = MACHINES / "tsai_pkm"
TOOL = MACHINES / "machine_tool_3axis"
ARM = MACHINES / "arm6r" / "arm6r.urdf"

# ----------------------------------------------------------------------------------- how many examples


def examples(weight: float) -> int:
    """The examples of one fuzz test: ``weight`` times the profile's ``max_examples``."""
    return max(1, round(settings.default.max_examples * weight))


def fuzz_settings(weight: float) -> settings:
    """No shrinking (a failing example is printed as generated: shrinking a slow loader takes minutes), no database."""
    return settings(
        max_examples=examples(weight), deadline=None, database=None, phases=(Phase.explicit, Phase.generate),
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much, HealthCheck.large_base_example],
    )


# ----------------------------------------------------------------------------------- mutations of values, trees and text

SPECIAL: list[Any] = [
    None, True, False, 0, -1, 1, 2, 0.5, -0.5, 1e-300, 1e308, -1e308, 10**30, math.nan, math.inf, -math.inf,
    "", " ", "x" * 300, "nan", "inf", "-inf", "1e999", "50", "50 m", "50 mm", "0.02 deg", "70 um", "1 furlong", "日本",
    "none", "datasheet", "grid", "exact", "full", "[", "&a", "*a", [], {}, [1, 2, 3], [0.0, 0.0], [[1]], {"a": 1}, {"label": "x"},
]
SCALARS = st.one_of(
    st.sampled_from(SPECIAL),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)


def paths_of(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys and indices) to a value inside a parsed YAML document, the root first."""
    found = [prefix]
    if isinstance(node, dict):
        for key, value in node.items():
            found += paths_of(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found += paths_of(value, (*prefix, index))
    return found


def _parent(document: Any, path: tuple) -> Any:
    node = document
    for step in path[:-1]:
        node = node[step]
    return node


@st.composite
def mutated_document(draw: st.DrawFn, document: Any, count: int = 3) -> Any:
    """``document`` (a deep copy) with 1 to ``count`` mutations: a value deleted, replaced, wrapped; a key renamed; an item repeated."""
    document = yaml.safe_load(yaml.safe_dump(document))
    for _ in range(draw(st.integers(1, count))):
        path = draw(st.sampled_from(paths_of(document)))
        if not path:
            if draw(st.booleans()):
                return draw(SCALARS)
            continue
        parent, key = _parent(document, path), path[-1]
        operation = draw(st.sampled_from(["delete", "replace", "replace", "wrap", "rename", "repeat", "negate"]))
        if operation == "delete":
            del parent[key]
        elif operation == "replace":
            parent[key] = draw(SCALARS)
        elif operation == "wrap":
            parent[key] = [parent[key]] if draw(st.booleans()) else {"value": parent[key]}
        elif operation == "rename" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["name", "label", "x", "", "type", "joint", "samples", "setups"]))] = parent.pop(key)
        elif operation == "repeat" and isinstance(parent, list):
            parent.insert(key, yaml.safe_load(yaml.safe_dump(parent[key])))
        elif operation == "negate":
            value = parent[key]
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                parent[key] = -value * draw(st.sampled_from([1, 10, 1000, 1e6]))
    return document


@st.composite
def mutated_text(draw: st.DrawFn, text: str) -> bytes:
    """``text`` with one textual mutation, as bytes: truncated, a line dropped or doubled, random bytes, another encoding."""
    lines = text.splitlines(keepends=True)
    operation = draw(st.sampled_from(["truncate", "drop", "double", "bytes", "encoding", "character", "swap", "empty"]))
    if operation == "truncate":
        return text.encode()[: draw(st.integers(0, len(text.encode())))]
    if operation == "drop" and lines:
        index = draw(st.integers(0, len(lines) - 1))
        return "".join(lines[:index] + lines[index + 1 :]).encode()
    if operation == "double" and lines:
        index = draw(st.integers(0, len(lines) - 1))
        return "".join(lines[: index + 1] + lines[index:]).encode()
    if operation == "bytes":
        data = text.encode()
        index = draw(st.integers(0, len(data)))
        return data[:index] + draw(st.binary(min_size=1, max_size=8)) + data[index:]
    if operation == "encoding":
        return text.replace("m", "µ", 1).encode(draw(st.sampled_from(["latin-1", "utf-16", "cp1252", "utf-32"])), errors="replace")
    if operation == "character" and text:
        index = draw(st.integers(0, len(text) - 1))
        return (text[:index] + draw(st.sampled_from(["\x00", "\t", ":", "-", "[", "{", "'", '"', "#", "\\", "\u2028", "é"])) + text[index + 1 :]).encode()
    if operation == "swap" and len(lines) > 1:
        a, b = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
        lines[a], lines[b] = lines[b], lines[a]
        return "".join(lines).encode()
    return b""


def yaml_variant(document: Any, text: str) -> st.SearchStrategy[bytes]:
    """A YAML file's bytes: its document mutated then dumped, or its text mutated."""
    dumped = mutated_document(document).map(lambda d: yaml.safe_dump(d, sort_keys=False, allow_unicode=True).encode())
    return st.one_of(dumped, dumped, mutated_text(text))


URDF_VALUES = ["nan", "inf", "-inf", "1", "", "a b c", "1e400 0 0", "0 0 0", "0 0 0 0", "nan 0 0", "0 1e308 0", "ghost", "base_link",
               "planar", "floating", "continuous", "fixed", "prismatic", "revolute", "-1", "1e308"]


@st.composite
def mutated_urdf(draw: st.DrawFn, text: str) -> bytes:
    """A URDF with 1 to 3 mutations of its XML (an element deleted or doubled, an attribute deleted or changed), or of its text."""
    if draw(st.integers(0, 4)) == 0:
        return draw(mutated_text(text))
    robot = ET.fromstring(text)
    for _ in range(draw(st.integers(1, 3))):
        elements = [(parent, child) for parent in robot.iter() for child in parent]
        if not elements:
            break
        parent, element = draw(st.sampled_from(elements))
        operation = draw(st.sampled_from(["delete", "double", "attribute", "attribute", "attribute", "drop_attribute"]))
        if operation == "delete":
            parent.remove(element)
        elif operation == "double":
            parent.append(copy.deepcopy(element))
        elif element.attrib:
            name = draw(st.sampled_from(sorted(element.attrib)))
            if operation == "drop_attribute":
                del element.attrib[name]
            else:
                links = [link.get("name", "") for link in robot.iter("link")]
                element.set(name, draw(st.one_of(st.sampled_from(URDF_VALUES), st.sampled_from(links), st.text(max_size=10))))
    return ET.tostring(robot, encoding="unicode").encode()


CSV_CELLS = ["nan", "inf", "-inf", "", "abc", "1e400", "1e308", "-1e308", "0x10", "1,2", " 1", "1e-320", "日本", "-0", "99999999999999999999"]


@st.composite
def mutated_csv(draw: st.DrawFn, text: str) -> bytes:
    """A CSV with 1 to 3 mutations: a cell changed, a row deleted or doubled, a column dropped, a header renamed, or its text mutated."""
    if draw(st.integers(0, 4)) == 0:
        return draw(mutated_text(text))
    rows = [line.split(",") if not line.startswith("#") else [line] for line in text.splitlines()]
    data = [i for i, row in enumerate(rows) if not row[0].startswith("#")]
    for _ in range(draw(st.integers(1, 3))):
        operation = draw(st.sampled_from(["cell", "cell", "cell", "delete", "double", "column", "header", "comment"]))
        row = draw(st.sampled_from(data)) if data else 0
        if operation == "cell" and data:
            cells = rows[row]
            cells[draw(st.integers(0, len(cells) - 1))] = draw(st.one_of(st.sampled_from(CSV_CELLS), st.floats().map(repr)))
        elif operation == "delete" and len(data) > 1:
            rows[row] = []
        elif operation == "double" and data:
            rows.insert(row, list(rows[row]))
        elif operation == "column" and data:
            column = draw(st.integers(0, max(len(rows[data[0]]) - 1, 0)))
            rows = [r[:column] + r[column + 1 :] if not (r and r[0].startswith("#")) else r for r in rows]
        elif operation == "header" and data:
            header = rows[data[0]]
            header[draw(st.integers(0, len(header) - 1))] = draw(st.sampled_from(["x", "sample", "", "radial", "qw", "joint", "X"]))
        elif operation == "comment":
            rows.insert(draw(st.integers(0, len(rows))), [draw(st.sampled_from(["# units: radial=mm", "# instrument: laser_tracker", "# setup: Z", "#"]))])
        data = [i for i, r in enumerate(rows) if r and not r[0].startswith("#")]
    return ("\n".join(",".join(r) for r in rows if r) + "\n").encode()


# ----------------------------------------------------------------------------------- what every example must do


SOURCES = ("kincal", "instruments", "plugins")
"""The folders of kincal's own code (a bug's site is its last frame there)."""
REPORT = os.environ.get("KINCAL_FUZZ_REPORT")
"""Set by ``benchmarks/fuzz.py``: each example's outcome is appended to this file (JSON lines), and a bug is recorded, not raised."""


EXAMPLE_SECONDS = 300
"""An example that takes longer is a hang (a valid run of the bundled files takes a few seconds)."""


def _hang(number: int, frame: object) -> None:
    raise TimeoutError(f"no answer within {EXAMPLE_SECONDS} s")


def examined(test: str, body: Callable[[], str], folder: str | Path) -> None:
    """Run one example's ``body`` (which returns ``accepted`` or ``refused``); with :data:`REPORT`, record its outcome.

    A bug's record also holds the example's files (``folder``'s, base64) to reproduce it.
    """
    previous = signal.signal(signal.SIGALRM, _hang)
    signal.alarm(EXAMPLE_SECONDS)
    try:
        outcome, detail = body(), ""
    except Exception as exc:  # a bug: an exception that is not a KincalError, a hang, or a broken promise about the output
        if not REPORT:
            raise
        ours = [(Path(f.filename).resolve(), f.lineno) for f in traceback.extract_tb(exc.__traceback__)]
        ours = [(path.relative_to(REPO), line) for path, line in ours if path.is_relative_to(REPO) and path.relative_to(REPO).parts[0] in SOURCES]
        site = f"{ours[-1][0]}:{ours[-1][1]}" if ours else "tests/test_fuzz.py"  # the last line of kincal's own code that raised
        outcome, detail = "bug", f"{type(exc).__name__} at {site}: {one_line(str(exc))[:400]}"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    if REPORT:
        record = {"test": test, "outcome": outcome, "detail": detail}
        if outcome == "bug":
            record["files"] = {str(f.relative_to(folder)): base64.b64encode(f.read_bytes()[:200_000]).decode()
                               for f in sorted(Path(folder).rglob("*")) if f.is_file()}
        with open(REPORT, "a", encoding="utf-8") as stream:
            stream.write(json.dumps(record) + "\n")


def run_cli(*argv: object) -> tuple[int, str, str]:
    """``kincal ARGV...`` in this process: (exit status, stdout, stderr); any exception but KincalError escapes."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def check_cli(outputs: Path | None, *argv: object) -> str:
    """The CLI ends with exit 0, or exit 1 (a failed check) or 2 (bad input), one ``kincal: error:`` line (the last) and ``outputs`` not created."""
    status, _, err = run_cli(*argv)
    assert "Traceback" not in err, err
    if status == 0:
        return "accepted"
    assert status in (1, 2), (status, err)
    errors = [line for line in err.splitlines() if line.startswith("kincal: error: ")]
    assert len(errors) == 1 and err.splitlines()[-1] == errors[0], err
    assert outputs is None or not outputs.exists(), f"{outputs} written by a failed command: {errors[0]}"
    return "refused"


def check_loader(call: Callable[[], object]) -> str:
    """``call()`` returns, or raises a KincalError with a one-line message."""
    try:
        call()
    except KincalError as exc:
        assert "\n" not in str(exc) and str(exc), repr(exc)
        return "refused"
    return "accepted"


def written(folder: Path, name: str, data: bytes) -> Path:
    path = folder / name
    path.write_bytes(data)
    return path


# ----------------------------------------------------------------------------------- the bundled files


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


TSAI_YAML = _text(TSAI / "tsai_pkm.yaml").replace("urdf: tsai_pkm.urdf", f"urdf: {TSAI / 'tsai_pkm.urdf'}")
TOOL_YAML = _text(TOOL / "machine_tool_3axis.yaml").replace("urdf: machine_tool_3axis.urdf", f"urdf: {TOOL / 'machine_tool_3axis.urdf'}")
SMALL_PAPER = (_text(TSAI / "paper_experiment.yaml").replace("samples: 51}", "samples: 8}").replace("method: grid", "method: exact")
               .replace("method: nonlinear", "method: linear") + "fit: {parameters: full}\n")
TOOL_EXPERIMENT = _text(TOOL / "interferometer_experiment.yaml").replace("samples: 11}", "samples: 4}").replace("shape: [5, 4, 3]", "shape: [2, 2, 2]")
MACHINE_FILES = {"tsai_pkm.yaml": (yaml.safe_load(TSAI_YAML), TSAI_YAML), "machine_tool_3axis.yaml": (yaml.safe_load(TOOL_YAML), TOOL_YAML)}
EXPERIMENT_FILES = {"paper.yaml": (yaml.safe_load(SMALL_PAPER), SMALL_PAPER), "tool.yaml": (yaml.safe_load(TOOL_EXPERIMENT), TOOL_EXPERIMENT)}
URDF_FILES = {"tsai": _text(TSAI / "tsai_pkm.urdf"), "arm6r": _text(ARM)}

machine_file = st.sampled_from(sorted(MACHINE_FILES)).flatmap(lambda name: st.tuples(st.just(name), yaml_variant(*MACHINE_FILES[name])))
experiment_file = st.sampled_from(sorted(EXPERIMENT_FILES)).flatmap(lambda name: st.tuples(st.just(name), yaml_variant(*EXPERIMENT_FILES[name])))
urdf_file = st.sampled_from(sorted(URDF_FILES)).flatmap(lambda name: st.tuples(st.just(name), mutated_urdf(URDF_FILES[name])))


def _measurements() -> dict[str, str]:
    """The small paper experiment's simulated ball-bar files (one run, kept for the session)."""
    from kincal.commands.run import simulated_measurements
    from kincal.identification.experiment import experiment_from_document
    from kincal.identification.pipeline import identify

    with tempfile.TemporaryDirectory() as scratch:
        result = identify(experiment_from_document(yaml.safe_load(SMALL_PAPER), Path(scratch) / "paper.yaml"))
        return {path.name: data.decode() for path, data, _ in simulated_measurements(Path(scratch), result)}


def _arm_postures(count: int = 15) -> str:
    """``count`` postures of arm6r with tool positions of its nominal geometry plus 0.1 mm noise (a joint + position CSV)."""
    import numpy as np

    from kincal import Kinematics
    from kincal.plugin.manager import load_machine

    machine = load_machine(ARM)
    rng = np.random.default_rng(11)
    q = rng.uniform(-2.0, 2.0, (count, 6))
    positions = Kinematics(machine).tool_pose(q)[:, :3, 3] + rng.normal(0.0, 1e-4, (count, 3))
    rows = [",".join([*machine.moving_joints, "x", "y", "z"])] + [",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(q, positions)]
    return "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def measurements() -> dict[str, str]:
    return _measurements()


@pytest.fixture(scope="module")
def postures() -> str:
    return _arm_postures()


# ----------------------------------------------------------------------------------- the loaders


@fuzz_settings(3)
@given(machine_file)
def test_mutated_machine_yaml_loads_or_is_a_kincal_error(case):
    from kincal.plugin.manager import load_machine

    name, data = case
    with tempfile.TemporaryDirectory() as folder:
        examined("machine_yaml", lambda: check_loader(lambda: load_machine(written(Path(folder), name, data))), folder)


@fuzz_settings(3)
@given(urdf_file)
def test_mutated_urdf_loads_or_is_a_kincal_error(case):
    from kincal.model.kinematics import Kinematics
    from kincal.plugin.manager import load_machine

    name, data = case
    with tempfile.TemporaryDirectory() as folder:
        urdf = written(Path(folder), f"{name}.urdf", data)
        path = urdf
        if name == "tsai":
            path = written(Path(folder), "tsai_pkm.yaml", TSAI_YAML.replace(f"urdf: {TSAI / 'tsai_pkm.urdf'}", f"urdf: {urdf}").encode())
        examined("urdf", lambda: check_loader(lambda: Kinematics(load_machine(path))), folder)


@fuzz_settings(3)
@given(experiment_file)
def test_mutated_experiment_loads_or_is_a_kincal_error(case):
    from kincal.identification.experiment import load_experiment
    from kincal.identification.limits import check_limits

    name, data = case
    with tempfile.TemporaryDirectory() as folder:
        examined("experiment_yaml", lambda: check_loader(lambda: check_limits(load_experiment(written(Path(folder), name, data)))), folder)


@fuzz_settings(3)
@given(st.data())
def test_mutated_csv_reads_or_is_a_kincal_error(measurements, postures, data):
    from kincal.files.joint_csv import read_joint_csv
    from kincal.identification.experiment import experiment_from_document

    with tempfile.TemporaryDirectory() as folder:
        if data.draw(st.booleans(), label="joint csv"):
            path = written(Path(folder), "postures.csv", data.draw(mutated_csv(postures)))
            joints = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
            examined("joint_csv", lambda: check_loader(lambda: read_joint_csv(path, {name: "angle" for name in joints}, joints)), folder)
        else:
            name = data.draw(st.sampled_from(sorted(measurements)), label="file")
            path = written(Path(folder), name, data.draw(mutated_csv(measurements[name])))
            experiment = experiment_from_document(yaml.safe_load(SMALL_PAPER), Path(folder) / "paper.yaml")
            entry = next(e for e in experiment.setups if f"{e.instrument_label}_{e.setup.label}.csv" == name)
            examined("measurement_csv", lambda: check_loader(lambda: entry.instrument.read(path, entry.setup)), folder)


# ----------------------------------------------------------------------------------- the command line


@fuzz_settings(1)
@given(st.one_of(machine_file, urdf_file))
def test_show_on_mutated_machine_files(case):
    name, data = case
    with tempfile.TemporaryDirectory() as folder:
        if name == "tsai":
            urdf = written(Path(folder), "tsai.urdf", data)
            path = written(Path(folder), "tsai_pkm.yaml", TSAI_YAML.replace(f"urdf: {TSAI / 'tsai_pkm.urdf'}", f"urdf: {urdf}").encode())
        else:
            path = written(Path(folder), name if name.endswith(".yaml") else f"{name}.urdf", data)
        examined("cli_show", lambda: check_cli(None, "show", path), folder)


@fuzz_settings(1)
@given(experiment_file)
def test_run_on_mutated_experiments_writes_only_on_success(case):
    name, data = case
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out"
        examined("cli_run", lambda: check_cli(out, "run", written(Path(folder), name, data), "--out", out), folder)


@fuzz_settings(1)
@given(st.data())
def test_identify_on_mutated_measurement_files_writes_only_on_success(measurements, data):
    with tempfile.TemporaryDirectory() as folder:
        given_files = Path(folder) / "measurements"
        given_files.mkdir()
        broken = data.draw(st.sampled_from(sorted(measurements)), label="file")
        for name, text in measurements.items():
            written(given_files, name, data.draw(mutated_csv(text)) if name == broken else text.encode())
        experiment = written(Path(folder), "paper.yaml", SMALL_PAPER.encode())
        out = Path(folder) / "out"
        examined("cli_identify", lambda: check_cli(out, "identify", experiment, "--measurements", given_files, "--out", out), folder)


@fuzz_settings(1)
@given(st.data())
def test_calibrate_on_mutated_postures_writes_only_on_success(postures, data):
    with tempfile.TemporaryDirectory() as folder:
        csv = written(Path(folder), "postures.csv", data.draw(mutated_csv(postures)))
        out = Path(folder) / "out"
        examined("cli_calibrate", lambda: check_cli(out, "calibrate", ARM, csv, "--tip", "tool0", "--noise", "0.1 mm", "--parameters", "offsets", "--out", out), folder)


def test_the_fuzz_bases_are_valid_and_the_mutations_change_them(measurements, postures):
    """Unmutated, every base file loads and runs (so a refusal in the fuzz comes from the mutation)."""
    with tempfile.TemporaryDirectory() as folder:
        for name, (_, text) in {**MACHINE_FILES, **EXPERIMENT_FILES}.items():
            path = written(Path(folder), name, text.encode())
            assert check_cli(None, "show" if name in MACHINE_FILES else "run", path) == "accepted", name
        given_files = Path(folder) / "measurements"
        given_files.mkdir()
        for name, text in measurements.items():
            written(given_files, name, text.encode())
        assert check_cli(None, "identify", written(Path(folder), "paper.yaml", SMALL_PAPER.encode()), "--measurements", given_files) == "accepted"
        csv = written(Path(folder), "postures.csv", postures.encode())
        assert check_cli(None, "calibrate", ARM, csv, "--tip", "tool0", "--noise", "0.1 mm", "--parameters", "offsets") == "accepted"
