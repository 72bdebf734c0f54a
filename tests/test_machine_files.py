"""The bundled machine files load and have the geometry their READMEs state.

These tests read the URDF and YAML files with yourdfpy, pinocchio, scipy and pyyaml only, not
with kincal, so that a fault in a machine file is told apart from a fault in kincal.

The Tsai PKM's geometry is checked against its vector kinematics (the NC's model, eq. 2 of the
paper): x + R b_i = A_i + q_i w_i with R = I, i.e. q_i = |x + b_i - A_i| for the platform
origin x. Closing the two loops of the URDF for those strut lengths must bring the platform to x
without rotating it: that checks the dimensions and Tsai's axis condition together.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from scipy.optimize import least_squares

MACHINES = Path(__file__).resolve().parent.parent / "machines"
TSAI_URDF = MACHINES / "tsai_pkm" / "tsai_pkm.urdf"
TSAI_YAML = MACHINES / "tsai_pkm" / "tsai_pkm.yaml"
ARM_URDF = MACHINES / "arm6r" / "arm6r.urdf"

# The Tsai PKM as documented in machines/tsai_pkm/README.md (m, base frame Z up).
LEGS = ("left", "right", "back")
GROUND_JOINT = {  # A_i, base frame
    "left": np.array([0.0, -0.55, 0.0]),
    "right": np.array([0.0, 0.55, 0.0]),
    "back": np.array([-1.0, 0.0, -0.8]),
}
PLATFORM_JOINT = {  # b_i, platform frame
    "left": np.array([0.0, -0.10, 0.0]),
    "right": np.array([0.0, 0.10, 0.0]),
    "back": np.array([-0.10, 0.0, 0.0]),
}
TOOL_IN_PLATFORM = np.array([0.0, 0.0, -0.10])
WORKSPACE_CENTER = np.array([0.0, 0.0, -0.9])
WORKSPACE_SIZE = np.array([0.38, 0.38, 0.76])
ACTUATED = tuple(f"{leg}_q" for leg in LEGS)
LOOPS = (("right_end", "platform_right"), ("back_end", "platform_back"))

# The paper's Table 1 (tolerance of each kind of ES) and Table 2 (the four ES it injects).
TABLE_1 = {
    "ground": "70 um",  # joint location on the fixed structure
    "ground_spider": "20 um",  # location error in joint spiders
    "end_joint": "30 um",  # joint location on each strut
    "actuator": "40 um",  # actuator accuracy (ball screw)
    "platform": "15 um",  # joint location on the mobile platform
    "bend": "0.02 deg",  # strut bending
    "torsion": "0.06 deg",  # strut torsion
}
TABLE_2 = {
    3: ("left_ground_axial", "left_j1", "tx"),
    7: ("back_ground_axial", "back_j1", "tx"),
    22: ("right_bend_x", "right_q", "rx"),
    33: ("back_torsion", "back_q", "rz"),
}


def strut_lengths(tool: np.ndarray) -> np.ndarray:
    """Inverse vector kinematics: q_i = |x + b_i - A_i|, x = tool - TOOL_IN_PLATFORM (m)."""
    platform = np.asarray(tool) - TOOL_IN_PLATFORM
    return np.array([np.linalg.norm(platform + PLATFORM_JOINT[leg] - GROUND_JOINT[leg]) for leg in LEGS])


def box_points(n: int) -> np.ndarray:
    """An n x n x n grid of tool points filling the workspace box (n = 2: its corners)."""
    u = np.linspace(-0.5, 0.5, n)
    return np.array([WORKSPACE_CENTER + np.array(s) * WORKSPACE_SIZE for s in itertools.product(u, repeat=3)])


class TsaiChain:
    """Pinocchio forward kinematics of the Tsai URDF tree and its loop-closure residual."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.actuated = [self.idx_q(name) for name in ACTUATED]
        self.passive = [i for i in range(model.nq) if i not in self.actuated]

    def idx_q(self, joint: str) -> int:
        return self.model.joints[self.model.getJointId(joint)].idx_q

    def pose(self, frame: str) -> pin.SE3:
        return self.data.oMf[self.model.getFrameId(frame)]

    def configuration(self, actuated: np.ndarray, passive: np.ndarray) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[self.actuated] = actuated
        q[self.passive] = passive
        return q

    def forward(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, q)

    def closure(self, actuated: np.ndarray, passive: np.ndarray) -> np.ndarray:
        """The 12 loop-closure errors log6(T_a^-1 T_b) of the two loops (m, then rad, per loop)."""
        self.forward(self.configuration(actuated, passive))
        return np.concatenate([pin.log6(self.pose(a).actInv(self.pose(b))).vector for a, b in LOOPS])

    def close_loops(self, actuated: np.ndarray) -> np.ndarray:
        """Solve the closure for the 12 passive joints (start: 0) and leave data at the solution."""
        solution = least_squares(
            lambda passive: self.closure(actuated, passive),
            np.zeros(12),
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
        )
        q = self.configuration(actuated, solution.x)
        self.forward(q)
        return q

    def closure_jacobian(self, actuated: np.ndarray, passive: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """d closure / d passive by central differences (12 x 12)."""
        columns = []
        for k in range(12):
            e = np.zeros(12)
            e[k] = step
            columns.append((self.closure(actuated, passive + e) - self.closure(actuated, passive - e)) / (2 * step))
        return np.column_stack(columns)


@pytest.fixture(scope="module")
def tsai_yaml() -> dict:
    with TSAI_YAML.open(encoding="utf-8") as stream:
        return yaml.safe_load(stream)


@pytest.fixture(scope="module")
def tsai_urdf() -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(TSAI_URDF), load_meshes=False, build_collision_scene_graph=False)


@pytest.fixture()
def chain() -> TsaiChain:
    return TsaiChain(pin.buildModelFromUrdf(str(TSAI_URDF)))


@pytest.fixture()
def home(tsai_yaml: dict) -> np.ndarray:
    """The YAML home strut lengths (the passive joints are 0 there)."""
    return np.array([tsai_yaml["home"][name] for name in ACTUATED])


# --- both URDFs load -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "root", "moving", "tip"),
    [(TSAI_URDF, "base_link", 15, "tool"), (ARM_URDF, "base_link", 6, "tool0")],
    ids=["tsai_pkm", "arm6r"],
)
def test_urdf_loads_in_yourdfpy_and_pinocchio(path: Path, root: str, moving: int, tip: str) -> None:
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert robot.base_link == root
    assert len(robot.actuated_joint_names) == moving
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == model.nv == moving
    assert model.existFrame(tip)


def test_no_joint_is_named_like_a_link() -> None:
    """Pinocchio refuses getFrameId on a name that is both a joint and a link."""
    for path in (TSAI_URDF, ARM_URDF):
        robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
        assert not set(robot.joint_map) & set(robot.link_map), path.name


# --- Tsai PKM: geometry ------------------------------------------------------------------------


def test_tsai_home_is_the_vector_kinematics_of_the_workspace_centre(home: np.ndarray) -> None:
    np.testing.assert_allclose(home, strut_lengths(WORKSPACE_CENTER), rtol=0, atol=1e-15)


def test_tsai_loops_closed_and_tool_at_home(chain: TsaiChain, home: np.ndarray) -> None:
    chain.forward(chain.configuration(home, np.zeros(12)))
    for a, b in LOOPS:
        np.testing.assert_allclose(chain.pose(a).translation, chain.pose(b).translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(chain.pose(a).rotation, chain.pose(b).rotation, rtol=0, atol=1e-12)
    np.testing.assert_allclose(chain.pose("tool").translation, WORKSPACE_CENTER, rtol=0, atol=1e-12)
    np.testing.assert_allclose(chain.pose("tool").rotation, np.eye(3), rtol=0, atol=1e-12)
    platform = WORKSPACE_CENTER - TOOL_IN_PLATFORM
    np.testing.assert_allclose(chain.pose("platform").translation, platform, rtol=0, atol=1e-12)


def test_tsai_strut_length_is_the_prismatic_joint_value_at_home(chain: TsaiChain, home: np.ndarray) -> None:
    chain.forward(chain.configuration(home, np.zeros(12)))
    for leg, q in zip(LEGS, home):
        a = chain.pose(f"{leg}_spider_ground").translation
        b = chain.pose(f"{leg}_end").translation
        np.testing.assert_allclose(a, GROUND_JOINT[leg], rtol=0, atol=1e-15)
        np.testing.assert_allclose(b, WORKSPACE_CENTER - TOOL_IN_PLATFORM + PLATFORM_JOINT[leg], rtol=0, atol=1e-12)
        assert abs(np.linalg.norm(b - a) - q) < 1e-12


def test_tsai_leg_axes_meet_the_tsai_condition_at_home(chain: TsaiChain, home: np.ndarray) -> None:
    """Per strut: j5 parallel to j1 (the ground revolute a1), j4 parallel to j2, both normal to the strut."""
    a1 = {"left": np.array([1.0, 0, 0]), "right": np.array([1.0, 0, 0]), "back": np.array([0, 1.0, 0])}
    chain.forward(chain.configuration(home, np.zeros(12)))
    model, data = chain.model, chain.data

    def axis(joint: str) -> np.ndarray:
        jid = model.getJointId(joint)
        local = {"RX": 0, "RY": 1, "RZ": 2, "PX": 0, "PY": 1, "PZ": 2}[model.joints[jid].shortname()[-2:]]
        return data.oMi[jid].rotation[:, local]

    for leg in LEGS:
        strut = GROUND_JOINT[leg] - chain.pose(f"{leg}_end").translation
        strut /= np.linalg.norm(strut)
        np.testing.assert_allclose(axis(f"{leg}_j1"), a1[leg], atol=1e-15)
        np.testing.assert_allclose(axis(f"{leg}_j5"), a1[leg], atol=1e-15)
        np.testing.assert_allclose(axis(f"{leg}_j4"), axis(f"{leg}_j2"), atol=1e-15)
        np.testing.assert_allclose(np.abs(axis(f"{leg}_q") @ strut), 1.0, atol=1e-15)
        assert abs(axis(f"{leg}_j1") @ strut) < 1e-15 and abs(axis(f"{leg}_j2") @ strut) < 1e-15


def test_tsai_closure_is_well_conditioned_at_home(chain: TsaiChain, home: np.ndarray) -> None:
    """12 closure equations, 12 passive joints: full rank (mobility 15 - 12 = 3), cond about 8.7."""
    jacobian = chain.closure_jacobian(home, np.zeros(12))
    assert np.linalg.matrix_rank(jacobian, tol=1e-6) == 12
    assert np.linalg.cond(jacobian) < 20


TOOL_POINTS = [*box_points(2), WORKSPACE_CENTER + [0.05, -0.12, 0.3], WORKSPACE_CENTER + [-0.17, 0.02, -0.21]]


@pytest.mark.parametrize("tool", TOOL_POINTS, ids=lambda t: "tool=({:+.2f},{:+.2f},{:+.2f})".format(*t))
def test_tsai_platform_translates_only(chain: TsaiChain, tool: np.ndarray) -> None:
    """Closing the loops for q_i = |x + b_i - A_i| reaches x with the platform unrotated."""
    q = chain.close_loops(strut_lengths(tool))
    np.testing.assert_allclose(chain.closure(q[chain.actuated], q[chain.passive]), 0.0, atol=1e-12)
    np.testing.assert_allclose(chain.pose("platform").rotation, np.eye(3), rtol=0, atol=1e-9)
    np.testing.assert_allclose(chain.pose("tool").translation, tool, rtol=0, atol=1e-9)
    for leg in LEGS:  # eq. (2) leg by leg: B_i = x + b_i and |B_i - A_i| = q_i
        b = chain.pose(f"{leg}_end").translation
        np.testing.assert_allclose(b, tool - TOOL_IN_PLATFORM + PLATFORM_JOINT[leg], rtol=0, atol=1e-9)
    model = chain.model
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)


def test_tsai_strut_stroke_covers_the_workspace(chain: TsaiChain) -> None:
    """Every tool point of the box (11^3 grid) needs strut lengths within the prismatic limits."""
    lengths = np.array([strut_lengths(tool) for tool in box_points(11)])
    lower = chain.model.lowerPositionLimit[chain.actuated]
    upper = chain.model.upperPositionLimit[chain.actuated]
    assert np.all(lengths >= lower) and np.all(lengths <= upper)


def perturbed_tool_motion(joint: str, component: str, step: float, tool: np.ndarray) -> float:
    """|tool displacement| / step when the origin of `joint` is perturbed by `step` in `component`.

    The perturbed joint origin is T_origin . Trans(t) . Rx Ry Rz (docs/machine-format.md).
    """
    model = pin.buildModelFromUrdf(str(TSAI_URDF))
    delta = pin.SE3.Identity()
    if component.startswith("t"):
        delta.translation = step * np.eye(3)["xyz".index(component[1])]
    else:
        delta.rotation = pin.utils.rotate(component[1], step)
    jid = model.getJointId(joint)
    model.jointPlacements[jid] = model.jointPlacements[jid] * delta
    chain = TsaiChain(model)
    chain.close_loops(strut_lengths(tool))
    return float(np.linalg.norm(chain.pose("tool").translation - tool)) / step


@pytest.mark.parametrize(
    ("joint", "component", "acts"),
    [
        ("left_j1", "tx", True),  # ES 3
        ("back_j1", "tx", True),  # ES 7
        ("right_q", "rx", True),  # ES 22: bending about the ground revolute direction
        ("back_q", "rz", True),  # ES 33: torsion of the horizontal strut
        ("right_q", "ry", False),  # ES 21: bending about the axis parallel to right_j2
        ("right_j4", "tx", False),  # ES 23: lateral shift of the platform U-joint on the strut
    ],
)
def test_tsai_error_source_effect_on_the_tool(joint: str, component: str, acts: bool) -> None:
    """The four ES of the paper's Table 2 move the tool; the bend about y and the end-joint shift cannot."""
    # a top corner of the box; sensitivities there: 0.25, 0.39, 0.049, 0.10 m per m or rad
    tool = WORKSPACE_CENTER + WORKSPACE_SIZE / 2 * np.array([-1.0, 1.0, 1.0])
    sensitivity = perturbed_tool_motion(joint, component, 1e-6, tool)
    assert (sensitivity > 1e-2) if acts else (sensitivity < 1e-5), sensitivity


# --- Tsai PKM: the YAML ------------------------------------------------------------------------


def test_tsai_yaml_names_exist_in_the_urdf(tsai_yaml: dict, tsai_urdf: yourdfpy.URDF) -> None:
    assert tsai_yaml["kincal_machine"] == 1 and tsai_yaml["name"] == "tsai_pkm"
    assert (TSAI_YAML.parent / tsai_yaml["urdf"]).resolve() == TSAI_URDF.resolve()
    assert tsai_yaml["base"] == tsai_urdf.base_link and tsai_yaml["tool"] in tsai_urdf.link_map
    assert tuple(tsai_yaml["actuated"]) == ACTUATED
    assert all(tsai_urdf.joint_map[name].type == "prismatic" for name in ACTUATED)
    assert tsai_yaml["task"] == ["x", "y", "z"]
    assert [tuple(loop["frames"]) for loop in tsai_yaml["loops"]] == list(LOOPS)
    assert all(loop["type"] == "full" for loop in tsai_yaml["loops"])
    assert all(frame in tsai_urdf.link_map for a_b in LOOPS for frame in a_b)
    assert set(tsai_yaml["home"]) <= set(tsai_urdf.joint_map)
    np.testing.assert_array_equal(tsai_yaml["workspace"]["center"], WORKSPACE_CENTER)
    np.testing.assert_array_equal(tsai_yaml["workspace"]["size"], WORKSPACE_SIZE)


def test_tsai_error_sources_are_numbered_1_to_36(tsai_yaml: dict, tsai_urdf: yourdfpy.URDF) -> None:
    sources = tsai_yaml["error_sources"]
    assert [es["index"] for es in sources] == list(range(1, 37))
    assert len({es["name"] for es in sources}) == 36
    for es in sources:
        assert set(es) <= {"index", "name", "joint", "component", "tolerance", "nc", "preferred", "meaning"}, es["name"]
        assert es["joint"] in tsai_urdf.joint_map, es["name"]
        assert isinstance(es["nc"], bool) and es["meaning"], es["name"]
        if es["component"] == "offset":
            assert es["joint"] in ACTUATED, es["name"]
        else:
            assert es["component"] in ("tx", "ty", "tz", "rx", "ry", "rz"), es["name"]


def test_tsai_error_sources_of_the_paper_table_2(tsai_yaml: dict) -> None:
    by_index = {es["index"]: es for es in tsai_yaml["error_sources"]}
    for index, (name, joint, component) in TABLE_2.items():
        es = by_index[index]
        assert (es["name"], es["joint"], es["component"]) == (name, joint, component)
    assert {es["index"] for es in tsai_yaml["error_sources"] if es.get("preferred")} == set(TABLE_2)


def test_tsai_error_source_blocks_and_tolerances(tsai_yaml: dict) -> None:
    """1-9 ground joints; then per strut: spider, actuator, bend y, bend x, end joint, torsion, platform x y z."""
    kinds = ["ground_spider", "actuator", "bend", "bend", "end_joint", "torsion", "platform", "platform", "platform"]
    by_index = {es["index"]: es for es in tsai_yaml["error_sources"]}
    for index in range(1, 10):
        assert by_index[index]["tolerance"] == TABLE_1["ground"]
        assert by_index[index]["joint"] == f"{LEGS[(index - 1) // 3]}_j1"
    for leg, start in zip(LEGS, (10, 19, 28)):
        for offset, kind in enumerate(kinds):
            es = by_index[start + offset]
            assert es["name"].startswith(f"{leg}_"), es["name"]
            assert es["tolerance"] == TABLE_1[kind], es["name"]
            is_rotation = es["component"].startswith("r")
            assert is_rotation == es["tolerance"].endswith("deg"), es["name"]


def test_tsai_nc_error_sources_are_the_vector_kinematics_parameters(tsai_yaml: dict) -> None:
    """nc: A_i (ES 1-9), the strut length offsets, b_i (the three <leg>_platform joints): 21."""
    nc = {es["index"] for es in tsai_yaml["error_sources"] if es["nc"]}
    assert nc == set(range(1, 10)) | {11, 20, 29} | set(range(16, 19)) | set(range(25, 28)) | set(range(34, 37))
    joints = {es["joint"] for es in tsai_yaml["error_sources"] if es["nc"]}
    assert joints == {f"{leg}_{part}" for leg in LEGS for part in ("j1", "q", "platform")}


# --- the 6R arm --------------------------------------------------------------------------------

UR5_DH = (  # (d, a, alpha) of joints 1..6, Universal Robots' standard DH parameters of the UR5
    (0.089159, 0.0, np.pi / 2),
    (0.0, -0.425, 0.0),
    (0.0, -0.39225, 0.0),
    (0.10915, 0.0, np.pi / 2),
    (0.09465, 0.0, -np.pi / 2),
    (0.0823, 0.0, 0.0),
)
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


def ur5_tool0(q: np.ndarray) -> np.ndarray:
    """tool0 in base_link: Rz(pi) . prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (UR's standard DH)."""
    transform = np.diag([-1.0, -1.0, 1.0, 1.0])
    for qi, (d, a, alpha) in zip(q, UR5_DH):
        c, s, ca, sa = np.cos(qi), np.sin(qi), np.cos(alpha), np.sin(alpha)
        link = np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1]])
        transform = transform @ link
    return transform


def test_arm6r_joints_in_chain_order() -> None:
    robot = yourdfpy.URDF.load(str(ARM_URDF), load_meshes=False, build_collision_scene_graph=False)
    assert tuple(robot.actuated_joint_names) == ARM_JOINTS
    assert all(robot.joint_map[name].type == "revolute" for name in ARM_JOINTS)
    assert all(np.array_equal(robot.joint_map[name].axis, [0, 0, 1]) for name in ARM_JOINTS)
    model = pin.buildModelFromUrdf(str(ARM_URDF))
    assert tuple(model.names)[1:] == ARM_JOINTS


def test_arm6r_is_the_ur5_dh_model() -> None:
    model = pin.buildModelFromUrdf(str(ARM_URDF))
    data = model.createData()
    tool0 = model.getFrameId("tool0")
    rng = np.random.default_rng(20240601)
    for q in [np.zeros(6), *rng.uniform(-np.pi, np.pi, size=(10, 6))]:
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[tool0].homogeneous, ur5_tool0(q), rtol=0, atol=1e-12)
    pin.framesForwardKinematics(model, data, np.zeros(6))
    np.testing.assert_allclose(data.oMf[tool0].translation, [0.81725, 0.19145, -0.005491], rtol=0, atol=1e-12)
