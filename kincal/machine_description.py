"""A machine: its URDF (nominal geometry) plus the YAML that calibration needs on top.

The YAML format is documented in ``docs/machine-format.md``. Loading validates every name
against the URDF and every quantity's unit; nothing here touches CasADi (that is
:mod:`kincal.kinematics`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import yaml

from kincal.basis import ErrorFunctionBasis
from kincal.errors import ConfigError, MachineDefinitionError, UnknownNameError
from kincal.parameters import COMPONENTS, ROTATIONS, TRANSLATIONS, Parameter, component_kind
from kincal.units import check_plausible_tolerance, parse_quantity
from kincal.yaml_block import key_path

TASK_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")
LOOP_TYPES = ("full", "position")
SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
DEFAULT_TRANSLATION_TOLERANCE = 1e-4
DEFAULT_ROTATION_TOLERANCE = 1e-3

MACHINE_KEYS = (
    "kincal_machine", "name", "urdf", "description", "base", "tool", "actuated", "task", "loops",
    "workspace", "home", "singularity_condition", "error_sources", "error_functions", "nc_model",
)
ES_KEYS = ("name", "index", "joint", "component", "tolerance", "nc", "preferred", "meaning")
ES_SHORTHAND_KEYS = ("joint", "constrained", "tolerance", "prefix", "nc", "preferred", "meaning")
EF_KEYS = ("name", "index", "joint", "component", "variable", "basis", "tolerance", "nc", "preferred", "meaning")


@dataclass(frozen=True)
class Joint:
    """One URDF joint, in SI units.

    Attributes:
        name: the URDF joint name.
        type: ``revolute`` (continuous joints too), ``prismatic`` or ``fixed``.
        parent: parent link name.
        child: child link name.
        origin: 4x4 homogeneous transform parent -> joint frame at q = 0.
        axis: unit axis in the joint frame.
        limits: (lower, upper) in m or rad, or None when unlimited.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float] | None


@dataclass(frozen=True)
class ErrorTerm:
    """How one parameter enters the kinematics.

    The deviation of ``component`` of ``joint``'s origin frame gets ``e[parameter] * phi(x)``,
    with ``phi = 1`` for an ES and ``phi = basis.functions(x)[term]`` for an EF coefficient,
    ``x`` the variable of joint ``variable``.
    """

    parameter: int
    joint: str
    component: str
    variable: str | None = None
    basis: ErrorFunctionBasis | None = None
    term: int = 0


@dataclass(frozen=True)
class Loop:
    """A loop closure: two frames that must coincide (``full``) or share their origin (``position``)."""

    name: str
    frame_a: str
    frame_b: str
    type: str

    @property
    def size(self) -> int:
        """Number of scalar closure equations."""
        return 6 if self.type == "full" else 3


@dataclass(frozen=True)
class Workspace:
    """A box in task coordinates (m, rad): ``center ± size / 2``."""

    center: np.ndarray
    size: np.ndarray

    def contains(self, task: np.ndarray, slack: float = 1e-9) -> np.ndarray:
        """Which rows of ``task`` (N x n_task) lie in the box."""
        return np.all(np.abs(task - self.center) <= self.size / 2 + slack, axis=-1)


@dataclass(frozen=True)
class Machine:
    """A machine description: nominal geometry and its calibration unknowns.

    Attributes:
        name: machine name.
        source: the YAML file (or the URDF when there is no YAML).
        urdf_path: the URDF file.
        root: the URDF root link.
        base: the base frame (a link); tool poses are expressed in it.
        tool: the tool frame (a link).
        joints: the joints on the paths root -> base, tool and loop frames, parents first.
        actuated: the joints the NC drives.
        task: the commanded tool coordinates (subset of x y z rx ry rz).
        loops: loop closures.
        workspace: the workspace box in task coordinates, or None.
        home: start values for Newton, per moving joint.
        parameters: the unknowns (ES, EF coefficients), in the order of the vector ``e``.
        error_terms: how each parameter enters the kinematics.
        singularity_condition: condition number above which a pose is singular.
        description: free text.
        nc_model: the raw ``nc_model`` block of the YAML (used by compensation).
    """

    name: str
    source: Path
    urdf_path: Path
    root: str
    base: str
    tool: str
    joints: tuple[Joint, ...]
    actuated: tuple[str, ...]
    task: tuple[str, ...]
    loops: tuple[Loop, ...]
    workspace: Workspace | None
    home: Mapping[str, float]
    parameters: tuple[Parameter, ...]
    error_terms: tuple[ErrorTerm, ...]
    singularity_condition: float = 1e8
    description: str = ""
    nc_model: Mapping[str, Any] = field(default_factory=dict)

    @property
    def moving_joints(self) -> tuple[str, ...]:
        """The joints with a variable, in the order of the configuration vector ``q``."""
        return tuple(j.name for j in self.joints if j.type != "fixed")

    @property
    def passive(self) -> tuple[str, ...]:
        """The moving joints the NC does not drive (solved by the loop closures)."""
        return tuple(name for name in self.moving_joints if name not in self.actuated)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the parameters, in the order of ``e``."""
        return tuple(p.name for p in self.parameters)

    def joint(self, name: str) -> Joint:
        """The joint called ``name``."""
        for candidate in self.joints:
            if candidate.name == name:
                return candidate
        raise UnknownNameError("joint", name, [j.name for j in self.joints])

    def parameter_index(self, name: str, where: str = "") -> int:
        """Position of the parameter called ``name`` in ``e``."""
        names = self.parameter_names
        if name not in names:
            raise UnknownNameError("error source", name, list(names), where)
        return names.index(name)

    def home_configuration(self) -> np.ndarray:
        """The start configuration ``q`` for Newton (m, rad)."""
        return np.array([self.home.get(name, 0.0) for name in self.moving_joints])


# ----------------------------------------------------------------------------------- URDF


def read_urdf(path: Path) -> tuple[str, dict[str, Joint]]:
    """Read a URDF's joints (no meshes are needed or loaded).

    Returns:
        The root link and the joints by name.

    Raises:
        MachineDefinitionError: the file is missing or not a URDF.
    """
    import yourdfpy

    if not path.is_file():
        raise MachineDefinitionError("URDF file not found", str(path))
    try:  # checked here: yourdfpy logs XML errors to stderr and then retries in recovery mode
        element = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as exc:
        raise MachineDefinitionError(f"not a readable URDF: not XML ({exc})", f"{path}:{exc.position[0]}") from exc
    if element.tag.rsplit("}", 1)[-1] != "robot":
        raise MachineDefinitionError(f"not a URDF: the root element is <{element.tag}>, expected <robot>", str(path))
    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # yourdfpy/lxml raise many kinds; all mean "not a URDF"
        first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, KeyError):
            first_line = f"an element lacks the attribute {exc}"
        raise MachineDefinitionError(f"not a readable URDF: {first_line}", str(path)) from exc
    joints: dict[str, Joint] = {}
    for raw in robot.robot.joints:
        kind = "revolute" if raw.type == "continuous" else raw.type
        origin = np.eye(4) if raw.origin is None else np.asarray(raw.origin, dtype=float)
        axis = np.array([1.0, 0.0, 0.0]) if raw.axis is None else np.asarray(raw.axis, dtype=float)
        norm = float(np.linalg.norm(axis))
        if kind != "fixed" and norm < 1e-9:
            raise MachineDefinitionError(f"joint '{raw.name}' has a zero axis", str(path))
        limits = None
        if raw.limit is not None and raw.type != "continuous" and raw.limit.lower is not None and raw.limit.upper is not None:
            if raw.limit.upper > raw.limit.lower:
                limits = (float(raw.limit.lower), float(raw.limit.upper))
        joints[raw.name] = Joint(raw.name, kind, raw.parent, raw.child, origin, axis / (norm or 1.0), limits)
    links = [link.name for link in robot.robot.links]
    children = {j.child for j in joints.values()}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise MachineDefinitionError(f"a URDF must have one root link, found {roots}", str(path))
    return roots[0], joints


def _chain_to(link: str, root: str, joint_of_child: Mapping[str, Joint]) -> list[Joint]:
    """The joints from the root down to ``link``, root first."""
    chain: list[Joint] = []
    while link != root:
        joint = joint_of_child[link]
        chain.append(joint)
        link = joint.parent
    return chain[::-1]


# ----------------------------------------------------------------------------------- YAML


class _Reader:
    """Typed access to a YAML mapping, with errors that name the file and the key path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def where(self, key: str) -> str:
        return key_path(str(self.path), key) if key else str(self.path)

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise ConfigError(f"expected a mapping, got {type(value).__name__}", self.where(key))
        unknown = [k for k in value if k not in allowed]
        if unknown:
            raise ConfigError(f"unknown key '{unknown[0]}'; accepted: {', '.join(allowed)}", self.where(f"{key}.{unknown[0]}" if key else unknown[0]))
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value:
            raise ConfigError(f"expected a non-empty string, got {value!r}", self.where(key))
        return value

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise ConfigError(f"expected true or false, got {value!r}", self.where(key))
        return value

    def strings(self, value: Any, key: str) -> list[str]:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"expected a list of names, got {value!r}", self.where(key))
        return value

    def vector(self, value: Any, key: str, size: int) -> np.ndarray:
        if not isinstance(value, list) or len(value) != size:
            raise ConfigError(f"expected a list of {size} numbers, got {value!r}", self.where(key))
        return np.array([parse_quantity(v, "length", self.where(f"{key}[{i}]")) for i, v in enumerate(value)])


def load_yaml(path: Path) -> Any:
    """Parse a YAML file; a syntax error becomes a one-line ``ConfigError`` with the line."""
    if not path.is_file():
        raise ConfigError("file not found", str(path))
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"invalid YAML: {problem}", f"{path}{line}") from exc


def load_machine(path: str | Path, bases: Mapping[str, type[ErrorFunctionBasis]] | None = None, tool: str | None = None) -> Machine:
    """Load a machine from its YAML file, or from a bare URDF (a serial machine).

    Args:
        path: ``NAME.yaml`` (with its URDF) or ``NAME.urdf``.
        bases: error-function bases by name (default: those of the plugins).
        tool: for a bare URDF, the tool link (default: the end of the longest chain).

    Raises:
        ConfigError, UnitError, MachineDefinitionError, UnknownNameError: the description is wrong.
    """
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return _machine_from_urdf(path, tool)
    if bases is None:
        from kincal.plugin_manager import default_registry

        bases = default_registry().bases
    raw = load_yaml(path)
    reader = _Reader(path)
    data = reader.mapping(raw, "", MACHINE_KEYS)
    for required in ("kincal_machine", "name", "urdf", "tool"):
        if required not in data:
            raise ConfigError(f"missing required key '{required}'", str(path))
    if data["kincal_machine"] != 1:
        raise ConfigError(f"unsupported schema version {data['kincal_machine']!r}; accepted: 1", reader.where("kincal_machine"))
    urdf_path = (path.parent / reader.string(data["urdf"], "urdf")).resolve()
    root, all_joints = read_urdf(urdf_path)
    links = {root} | {j.child for j in all_joints.values()}

    def link_name(value: Any, key: str) -> str:
        name = reader.string(value, key)
        if name not in links:
            raise UnknownNameError("frame", name, sorted(links), reader.where(key))
        return name

    base = link_name(data.get("base", root), "base")
    tool_link = link_name(data["tool"], "tool")
    loops: list[Loop] = []
    for i, block in enumerate(data.get("loops") or []):
        key = f"loops[{i}]"
        block = reader.mapping(block, key, ("name", "frames", "type"))
        frames = reader.strings(block.get("frames"), f"{key}.frames")
        if len(frames) != 2:
            raise ConfigError(f"a loop names exactly two frames, got {len(frames)}", reader.where(f"{key}.frames"))
        kind = block.get("type", "full")
        if kind not in LOOP_TYPES:
            raise ConfigError(f"unknown loop type {kind!r}; accepted: {', '.join(LOOP_TYPES)}", reader.where(f"{key}.type"))
        loops.append(Loop(str(block.get("name", f"loop{i}")), link_name(frames[0], f"{key}.frames[0]"), link_name(frames[1], f"{key}.frames[1]"), kind))

    joint_of_child = {j.child: j for j in all_joints.values()}
    used = _used_joints(root, [base, tool_link, *(f for loop in loops for f in (loop.frame_a, loop.frame_b))], joint_of_child)
    _check_joint_types(used, urdf_path)
    used_names = [j.name for j in used]
    moving = [j.name for j in used if j.type != "fixed"]

    actuated = reader.strings(data.get("actuated", moving if not loops else []), "actuated")
    for i, name in enumerate(actuated):
        if name not in moving:
            raise UnknownNameError("actuated joint", name, moving, reader.where(f"actuated[{i}]"))
    task = reader.strings(data.get("task", list(TASK_COORDINATES[: min(6, len(actuated))])), "task")
    for i, name in enumerate(task):
        if name not in TASK_COORDINATES:
            raise ConfigError(f"unknown task coordinate '{name}'; accepted: {', '.join(TASK_COORDINATES)}", reader.where(f"task[{i}]"))
    if len(task) != len(actuated):
        raise MachineDefinitionError(
            f"{len(task)} task coordinates but {len(actuated)} actuated joints; the NC needs one command per coordinate", reader.where("task")
        )
    workspace = None
    if "workspace" in data:
        block = reader.mapping(data["workspace"], "workspace", ("center", "size"))
        center = reader.vector(block.get("center"), "workspace.center", len(task))
        size = reader.vector(block.get("size"), "workspace.size", len(task))
        if np.any(size < 0):
            raise ConfigError("workspace sizes must be >= 0", reader.where("workspace.size"))
        workspace = Workspace(center, size)
    home = {}
    for name, value in (reader.mapping(data.get("home", {}), "home", tuple(moving)) or {}).items():
        kind = "length" if all_joints[name].type == "prismatic" else "angle"
        home[name] = parse_quantity(value, kind, reader.where(f"home.{name}"))
    for name in moving:
        if name not in home:
            home[name] = _default_home(all_joints[name])
    condition = data.get("singularity_condition", 1e8)
    if isinstance(condition, bool) or not isinstance(condition, (int, float)) or condition <= 1:
        raise ConfigError(f"expected a number > 1, got {condition!r}", reader.where("singularity_condition"))

    parameters: list[Parameter] = []
    terms: list[ErrorTerm] = []
    for i, block in enumerate(data.get("error_sources") or []):
        _read_error_source(reader, block, f"error_sources[{i}]", all_joints, used_names, actuated, parameters, terms)
    for i, block in enumerate(data.get("error_functions") or []):
        _read_error_function(reader, block, f"error_functions[{i}]", all_joints, used_names, moving, bases, parameters, terms)
    _check_unique(parameters, reader)
    description = data.get("description", "")
    nc_model = data.get("nc_model") or {}
    if not isinstance(nc_model, dict):
        raise ConfigError("expected a mapping", reader.where("nc_model"))
    return Machine(
        name=reader.string(data["name"], "name"), source=path, urdf_path=urdf_path, root=root, base=base, tool=tool_link,
        joints=tuple(used), actuated=tuple(actuated), task=tuple(task), loops=tuple(loops), workspace=workspace,
        home=home, parameters=tuple(parameters), error_terms=tuple(terms), singularity_condition=float(condition),
        description=str(description), nc_model=nc_model,
    )


def _used_joints(root: str, frames: list[str], joint_of_child: Mapping[str, Joint]) -> list[Joint]:
    """The joints on the paths from the root to ``frames``, each once, chain by chain (parents first)."""
    seen: dict[str, Joint] = {}
    for frame in frames:
        for joint in _chain_to(frame, root, joint_of_child):
            seen.setdefault(joint.name, joint)
    return list(seen.values())


def _check_joint_types(joints: list[Joint], urdf_path: Path) -> None:
    for joint in joints:
        if joint.type not in SUPPORTED_JOINT_TYPES:
            raise MachineDefinitionError(
                f"joint '{joint.name}' has type '{joint.type}'; supported: {', '.join(SUPPORTED_JOINT_TYPES)}", str(urdf_path)
            )


def _default_home(joint: Joint) -> float:
    if joint.limits is None or joint.limits[0] <= 0.0 <= joint.limits[1]:
        return 0.0
    return 0.5 * (joint.limits[0] + joint.limits[1])


def _joint_name(reader: _Reader, value: Any, key: str, all_joints: Mapping[str, Joint], used: list[str]) -> str:
    name = reader.string(value, key)
    if name not in all_joints:
        raise UnknownNameError("joint", name, list(all_joints), reader.where(key))
    if name not in used:
        raise MachineDefinitionError(f"joint '{name}' is not on a path from the root to the base, tool or loop frames", reader.where(key))
    return name


def _tolerance(reader: _Reader, value: Any, kind: str, key: str) -> float:
    tol = parse_quantity(value, kind, reader.where(key))
    check_plausible_tolerance(tol, kind, reader.where(key))
    return tol


def _next_index(parameters: list[Parameter]) -> int:
    return max((p.index for p in parameters), default=0) + 1


def _read_error_source(
    reader: _Reader, block: Any, key: str, all_joints: Mapping[str, Joint], used: list[str], actuated: list[str],
    parameters: list[Parameter], terms: list[ErrorTerm],
) -> None:
    if isinstance(block, dict) and "constrained" in block:
        _read_shorthand(reader, block, key, all_joints, used, actuated, parameters, terms)
        return
    block = reader.mapping(block, key, ES_KEYS)
    for required in ("name", "joint", "component", "tolerance"):
        if required not in block:
            raise ConfigError(f"missing required key '{required}'", reader.where(key))
    joint = all_joints[_joint_name(reader, block["joint"], f"{key}.joint", all_joints, used)]
    component = _component(reader, block["component"], f"{key}.component", joint)
    kind = component_kind(component, joint.type)
    index = block.get("index", _next_index(parameters))
    if isinstance(index, bool) or not isinstance(index, int) or index < 1:
        raise ConfigError(f"expected a whole number >= 1, got {index!r}", reader.where(f"{key}.index"))
    parameters.append(Parameter(
        name=reader.string(block["name"], f"{key}.name"), index=index, kind=kind,
        tolerance=_tolerance(reader, block["tolerance"], kind, f"{key}.tolerance"),
        preferred=reader.boolean(block.get("preferred", False), f"{key}.preferred"),
        nc=reader.boolean(block.get("nc", False), f"{key}.nc"), meaning=str(block.get("meaning", "")),
    ))
    terms.append(ErrorTerm(len(parameters) - 1, joint.name, component))


def _component(reader: _Reader, value: Any, key: str, joint: Joint) -> str:
    if value not in COMPONENTS:
        raise ConfigError(f"unknown component {value!r}; accepted: {', '.join(COMPONENTS)}", reader.where(key))
    if value == "offset" and joint.type == "fixed":
        raise ConfigError(f"joint '{joint.name}' is fixed and has no offset", reader.where(key))
    return value


def constrained_components(joint: Joint, actuated: bool) -> list[str]:
    """The paper's rule: the components a joint constrains, plus the offset of an actuated joint.

    A revolute joint about a frame axis constrains the five components other than the
    rotation about it; a prismatic one the five other than the translation along it; a fixed
    joint all six.

    Raises:
        MachineDefinitionError: the axis is not a frame axis (write the components explicitly).
    """
    if joint.type == "fixed":
        return [*TRANSLATIONS, *ROTATIONS]
    axis = np.abs(joint.axis)
    along = int(np.argmax(axis))
    if abs(axis[along] - 1.0) > 1e-9:
        raise MachineDefinitionError(
            f"joint '{joint.name}' has axis {joint.axis.tolist()}, not a frame axis; list its error sources explicitly"
        )
    moving = (ROTATIONS if joint.type == "revolute" else TRANSLATIONS)[along]
    components = [c for c in (*TRANSLATIONS, *ROTATIONS) if c != moving]
    return components + (["offset"] if actuated else [])


def _read_shorthand(
    reader: _Reader, block: dict[str, Any], key: str, all_joints: Mapping[str, Joint], used: list[str], actuated: list[str],
    parameters: list[Parameter], terms: list[ErrorTerm],
) -> None:
    block = reader.mapping(block, key, ES_SHORTHAND_KEYS)
    if not reader.boolean(block["constrained"], f"{key}.constrained"):
        raise ConfigError("'constrained: false' generates nothing; list the error sources explicitly", reader.where(f"{key}.constrained"))
    joint = all_joints[_joint_name(reader, block.get("joint"), f"{key}.joint", all_joints, used)]
    tolerances = reader.mapping(block.get("tolerance"), f"{key}.tolerance", ("translation", "rotation", "offset"))
    prefix = reader.string(block.get("prefix", joint.name), f"{key}.prefix")
    try:
        components = constrained_components(joint, joint.name in actuated)
    except MachineDefinitionError as exc:
        raise MachineDefinitionError(exc.message, reader.where(f"{key}.joint")) from exc
    for component in components:
        kind = component_kind(component, joint.type)
        group = "offset" if component == "offset" else ("translation" if component in TRANSLATIONS else "rotation")
        if group not in tolerances:
            raise ConfigError(f"missing tolerance for the {group} components", reader.where(f"{key}.tolerance"))
        parameters.append(Parameter(
            name=f"{prefix}_{component}", index=_next_index(parameters), kind=kind,
            tolerance=_tolerance(reader, tolerances[group], kind, f"{key}.tolerance.{group}"),
            preferred=reader.boolean(block.get("preferred", False), f"{key}.preferred"),
            nc=reader.boolean(block.get("nc", False), f"{key}.nc"), meaning=str(block.get("meaning", "")),
        ))
        terms.append(ErrorTerm(len(parameters) - 1, joint.name, component))


def _read_error_function(
    reader: _Reader, block: Any, key: str, all_joints: Mapping[str, Joint], used: list[str], moving: list[str],
    bases: Mapping[str, type[ErrorFunctionBasis]], parameters: list[Parameter], terms: list[ErrorTerm],
) -> None:
    if not isinstance(block, dict):
        raise ConfigError(f"expected a mapping, got {type(block).__name__}", reader.where(key))
    basis_name = block.get("basis")
    if basis_name not in bases:
        raise UnknownNameError("error-function basis", str(basis_name), sorted(bases), reader.where(f"{key}.basis"))
    basis_class = bases[basis_name]
    block = reader.mapping(block, key, EF_KEYS + tuple(basis_class.options))
    for required in ("name", "joint", "component", "tolerance"):
        if required not in block:
            raise ConfigError(f"missing required key '{required}'", reader.where(key))
    joint = all_joints[_joint_name(reader, block["joint"], f"{key}.joint", all_joints, used)]
    component = _component(reader, block["component"], f"{key}.component", joint)
    variable = reader.string(block.get("variable", joint.name), f"{key}.variable")
    if variable not in moving:
        raise UnknownNameError("joint variable", variable, moving, reader.where(f"{key}.variable"))
    limits = all_joints[variable].limits
    half_range = 0.5 * (limits[1] - limits[0]) if limits is not None else math.pi
    options = {k: v for k, v in block.items() if k in basis_class.options}
    basis = basis_class(options, reader.where(key), half_range)
    kind = component_kind(component, joint.type)
    tolerance = _tolerance(reader, block["tolerance"], kind, f"{key}.tolerance")
    name = reader.string(block["name"], f"{key}.name")
    for term, suffix in enumerate(basis.suffixes()):
        parameters.append(Parameter(
            name=f"{name}_{suffix}", index=_next_index(parameters), kind=kind, tolerance=tolerance * basis.coefficient_scale(term),
            preferred=reader.boolean(block.get("preferred", False), f"{key}.preferred"),
            nc=reader.boolean(block.get("nc", False), f"{key}.nc"), meaning=str(block.get("meaning", "")),
        ))
        terms.append(ErrorTerm(len(parameters) - 1, joint.name, component, variable, basis, term))


def _check_unique(parameters: list[Parameter], reader: _Reader) -> None:
    names: set[str] = set()
    indexes: set[int] = set()
    for p in parameters:
        if p.name in names:
            raise ConfigError(f"error source name '{p.name}' is used twice", reader.where("error_sources"))
        if p.index in indexes:
            raise ConfigError(f"error source index {p.index} is used twice (at '{p.name}')", reader.where("error_sources"))
        names.add(p.name)
        indexes.add(p.index)


def _machine_from_urdf(path: Path, tool: str | None) -> Machine:
    """A serial machine from a bare URDF, with the default error sources (docs/machine-format.md)."""
    root, all_joints = read_urdf(path)
    joint_of_child = {j.child: j for j in all_joints.values()}
    links = [root, *(j.child for j in all_joints.values())]
    if tool is None:
        tool = max(links, key=lambda link: (sum(j.type != "fixed" for j in _chain_to(link, root, joint_of_child)), len(_chain_to(link, root, joint_of_child))))
    elif tool not in links:
        raise UnknownNameError("frame", tool, links, str(path))
    chain = _chain_to(tool, root, joint_of_child)
    _check_joint_types(chain, path)
    moving = [j.name for j in chain if j.type != "fixed"]
    parameters: list[Parameter] = []
    terms: list[ErrorTerm] = []
    for joint in chain:
        components = [*TRANSLATIONS, *ROTATIONS] + (["offset"] if joint.type != "fixed" else [])
        for component in components:
            kind = component_kind(component, joint.type)
            tolerance = DEFAULT_TRANSLATION_TOLERANCE if kind == "length" else DEFAULT_ROTATION_TOLERANCE
            parameters.append(Parameter(f"{joint.name}_{component}", len(parameters) + 1, kind, tolerance))
            terms.append(ErrorTerm(len(parameters) - 1, joint.name, component))
    return Machine(
        name=path.stem, source=path, urdf_path=path.resolve(), root=root, base=root, tool=tool, joints=tuple(chain),
        actuated=tuple(moving), task=TASK_COORDINATES[: min(6, len(moving))], loops=(), workspace=None,
        home={name: _default_home(all_joints[name]) for name in moving}, parameters=tuple(parameters), error_terms=tuple(terms),
        description=f"serial chain {root} -> {tool} from {path.name}",
    )
