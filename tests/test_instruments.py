"""The built-in instruments: measurement equations, Jacobians, trajectories, CSV files."""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from kincal.instruments.ballbar import Ballbar, BallbarSetup
from kincal.instruments.laser_interferometer import InterferometerSetup, LaserInterferometer
from kincal.instruments.laser_tracker import LaserTracker, TrackerSetup
from kincal.instruments.r_test import RTest
from kincal.instruments.sphere_probe import SphereProbe
from scipy.spatial.transform import Rotation

from kincal.errors import ConfigError, MeasurementFileError, UnitError
from kincal.plugin.instrument import Instrument, perpendicular_axes
from kincal.plugin.sphere_setup import SphereSetup


def coordinate(low: float = -1.0, high: float = 1.0) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


vectors = st.lists(coordinate(), min_size=3, max_size=3)
offsets = st.lists(coordinate(-0.2, 0.2), min_size=3, max_size=3)
rotations = st.lists(coordinate(-math.pi, math.pi), min_size=3, max_size=3).map(lambda w: Rotation.from_rotvec(w).as_matrix())
directions = vectors.filter(lambda v: np.linalg.norm(v) > 0.1)


def errors_for(instrument: Instrument[Any]) -> st.SearchStrategy[np.ndarray]:
    """Instrument ES values within five tolerances."""
    tolerances = [p.tolerance for p in instrument.error_sources("e")]
    return st.tuples(*(coordinate(-5 * t, 5 * t) for t in tolerances)).map(np.array)


BALLBAR = Ballbar({}, "test")
R_TEST = RTest({}, "test")
R_TEST_4 = RTest({"sensors": 4}, "test")
SPHERE_PROBE = SphereProbe({}, "test")
INTERFEROMETER = LaserInterferometer({}, "test")
TRACKER = LaserTracker({}, "test")

ballbar_blocks = st.fixed_dictionaries(
    {
        "label": st.just("A"),
        "table_ball": vectors,
        "tool_ball": offsets,
        "radius": coordinate(0.05, 0.5),
        "samples": st.integers(3, 60),
    },
    optional={"start_angle": coordinate(-math.pi, math.pi), "direction": st.sampled_from(["ccw", "cw"])},
).flatmap(
    lambda block: st.one_of(
        st.sampled_from(["XY", "YZ", "ZX"]).map(lambda plane: {**block, "plane": plane}),
        directions.map(lambda normal: {**block, "normal": normal}),
    )
)
interferometer_blocks = st.fixed_dictionaries(
    {
        "label": st.just("X"),
        "start": vectors,
        "direction": directions,
        "length": coordinate(0.01, 2.0),
        "samples": st.integers(2, 20),
        "bidirectional": st.booleans(),
        "target": offsets,
    }
)
tracker_blocks = st.fixed_dictionaries(
    {
        "label": st.just("C"),
        "tracker_position": st.lists(coordinate(-3.0, 3.0), min_size=3, max_size=3),
        "tracker_rpy": st.lists(coordinate(-math.pi, math.pi), min_size=3, max_size=3),
        "reflector": offsets,
        "points": st.lists(st.lists(coordinate(), min_size=3, max_size=3), min_size=1, max_size=5),
    }
)

sphere_blocks = st.fixed_dictionaries(
    {"label": st.just("S"), "sphere": vectors, "offset": offsets},
).flatmap(
    lambda block: st.one_of(
        st.tuples(coordinate(0.0, math.pi), coordinate(-7.0, 7.0), coordinate(-7.0, 7.0), st.integers(1, 20)).map(
            lambda t: {**block, "tilt": t[0], "azimuth": [t[1], t[2]], "samples": t[3]}),
        st.lists(directions, min_size=1, max_size=5).map(lambda axes: {**block, "axes": axes}),
    )
)


def ballbar_numpy(s: BallbarSetup, p: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    ball = p + r @ (np.array(s.tool_ball) + e[4:7])
    return np.array([np.linalg.norm(ball - (np.array(s.table_ball) + e[1:4])) - (s.radius + e[0])])


def interferometer_numpy(s: InterferometerSetup, p: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The beam by two rotations: about e2 by a1 (tilts d0 towards e1), then towards e2 by a2."""
    d0, e2 = np.array(s.direction), np.array(s.e2)
    tilted = Rotation.from_rotvec(e[0] * e2).apply(d0)
    axis = np.cross(tilted, e2)
    beam = Rotation.from_rotvec(e[1] * axis / np.linalg.norm(axis)).apply(tilted)
    return np.array([(1 + e[3]) * beam @ (p + r @ np.array(s.target) - np.array(s.start)) + e[2]])


def tracker_numpy(s: TrackerSetup, p: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    nominal = Rotation.from_euler("xyz", s.tracker_rpy).as_matrix()  # extrinsic: Rz Ry Rx
    tracker = nominal @ Rotation.from_euler("XYZ", e[3:6]).as_matrix()  # intrinsic: Rx Ry Rz
    return tracker.T @ (p + r @ (np.array(s.reflector) + e[6:9]) - (np.array(s.tracker_position) + e[0:3]))


def sphere_offset_numpy(s: SphereSetup, p: np.ndarray, r: np.ndarray, sphere_error: np.ndarray, offset_error: np.ndarray) -> np.ndarray:
    """The sphere centre from the spindle point in the tool frame's axes."""
    return r.T @ (np.array(s.sphere) + sphere_error - p) - (np.array(s.offset) + offset_error)


def r_test_numpy(s: SphereSetup, p: np.ndarray, r: np.ndarray, e: np.ndarray, sensors: int = 3) -> np.ndarray:
    """Three cube edges at sqrt(1/3) from the spindle axis, 120 deg apart from tool x, then the axis: each reads its component."""
    edges = [[math.sqrt(2 / 3) * math.cos(k * 2 * math.pi / 3), math.sqrt(2 / 3) * math.sin(k * 2 * math.pi / 3), math.sqrt(1 / 3)] for k in range(3)]
    return np.array([*edges, [0.0, 0.0, 1.0]])[:sensors] @ sphere_offset_numpy(s, p, r, e[0:3], e[3:6])


def sphere_probe_numpy(s: SphereSetup, p: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    return sphere_offset_numpy(s, p, r, e[3:6], e[0:3])


def evaluate(instrument: Instrument[Any], setup: Any, p: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    return np.array(instrument.measurement(setup)(position=p, rotation=r, errors=e)["reading"]).ravel()


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def check_jacobians(instrument: Instrument[Any], setup: Any, p: np.ndarray, r: np.ndarray, e: np.ndarray) -> None:
    """AD Jacobians (casadi ``jacobian``) equal central differences.

    The rotation is perturbed in the base frame, ``R(w) = exp([w]x) R``, so
    ``dm/dw_k = dm/dvec(R) · vec([e_k]x R)`` (vec column-major, as CasADi's).
    """
    f = instrument.measurement(setup)
    x = [ca.SX.sym("p", 3), ca.SX.sym("R", 3, 3), ca.SX.sym("e", len(e))]
    out = f(*x)
    jac = ca.Function("jacobians", x, [ca.jacobian(out, x[0]), ca.jacobian(out, x[1]), ca.jacobian(out, x[2])])
    j_p, j_r, j_e = (np.array(j) for j in jac(p, r, e))
    h = 1e-6

    def central(plus: tuple[Any, Any, Any], minus: tuple[Any, Any, Any]) -> np.ndarray:
        return (evaluate(instrument, setup, *plus) - evaluate(instrument, setup, *minus)) / (2 * h)

    unit, turn = np.eye(3), lambda w: Rotation.from_rotvec(w).as_matrix()
    fd_p = np.column_stack([central((p + h * unit[k], r, e), (p - h * unit[k], r, e)) for k in range(3)])
    fd_w = np.column_stack([
        central((p, turn(h * unit[k]) @ r, e), (p, turn(-h * unit[k]) @ r, e))
        for k in range(3)
    ])
    ad_w = np.column_stack([j_r @ (skew(unit[k]) @ r).flatten(order="F") for k in range(3)])
    step = np.eye(len(e))
    fd_e = np.column_stack([central((p, r, e + h * step[k]), (p, r, e - h * step[k])) for k in range(len(e))])
    np.testing.assert_allclose(j_p, fd_p, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(ad_w, fd_w, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(j_e, fd_e, rtol=1e-6, atol=1e-8)


CASES = [
    (BALLBAR, ballbar_blocks, ballbar_numpy),
    (INTERFEROMETER, interferometer_blocks, interferometer_numpy),
    (TRACKER, tracker_blocks, tracker_numpy),
    (R_TEST, sphere_blocks, r_test_numpy),
    (R_TEST_4, sphere_blocks, lambda *args: r_test_numpy(*args, sensors=4)),
    (SPHERE_PROBE, sphere_blocks, sphere_probe_numpy),
]


@pytest.mark.parametrize(("instrument", "blocks", "reference"), CASES, ids=[f"{i.name}{i.reading_size}" if i.name == "r_test" else i.name for i, _, _ in CASES])
def test_measurement_equals_numpy(instrument: Instrument[Any], blocks: Any, reference: Any) -> None:
    @given(block=blocks, p=vectors.map(np.array), r=rotations, e=errors_for(instrument))
    def check(block: dict[str, Any], p: np.ndarray, r: np.ndarray, e: np.ndarray) -> None:
        setup = instrument.parse_setup(block, "test")
        np.testing.assert_allclose(evaluate(instrument, setup, p, r, e), reference(setup, p, r, e), rtol=1e-12, atol=1e-12)

    check()


@pytest.mark.parametrize(("instrument", "blocks", "reference"), CASES, ids=[f"{i.name}{i.reading_size}" if i.name == "r_test" else i.name for i, _, _ in CASES])
def test_jacobian_equals_central_differences(instrument: Instrument[Any], blocks: Any, reference: Any) -> None:
    @given(block=blocks, p=vectors.map(np.array), r=rotations, e=errors_for(instrument))
    def check(block: dict[str, Any], p: np.ndarray, r: np.ndarray, e: np.ndarray) -> None:
        setup = instrument.parse_setup(block, "test")
        if isinstance(setup, BallbarSetup):
            assume(np.linalg.norm(p + r @ np.array(setup.tool_ball) - np.array(setup.table_ball)) > 0.02)
        check_jacobians(instrument, setup, p, r, e)

    check()


def test_measurement_function_has_named_inputs_and_output() -> None:
    setup = TRACKER.parse_setup({"label": "C", "tracker_position": [2, 0, 0], "points": [[0, 0, 0]]}, "test")
    f = TRACKER.measurement(setup)
    assert f.name_in() == ["position", "rotation", "errors"]
    assert f.name_out() == ["reading"]
    assert (f.size_in(0), f.size_in(1), f.size_in(2), f.size_out(0)) == ((3, 1), (3, 3), (9, 1), (3, 1))


def test_error_sources_are_labelled_and_counted() -> None:
    assert [p.name for p in BALLBAR.error_sources("bb")] == [
        "bb_length", "bb_table_ball_x", "bb_table_ball_y", "bb_table_ball_z", "bb_tool_ball_x", "bb_tool_ball_y", "bb_tool_ball_z",
    ]
    assert len(INTERFEROMETER.error_sources("li")) == 4
    assert len(TRACKER.error_sources("lt")) == 9
    for instrument in (BALLBAR, INTERFEROMETER, TRACKER):
        parameters = instrument.error_sources("x")
        assert all(p.source == "x" and p.name.startswith("x_") and p.tolerance > 0 for p in parameters)
        assert [p.index for p in parameters] == list(range(1, len(parameters) + 1))


# --- ball bar ---------------------------------------------------------------------------------


@given(block=ballbar_blocks, end=st.one_of(st.none(), coordinate(-math.pi, math.pi)))
def test_ballbar_reads_zero_without_errors(block: dict[str, Any], end: float | None) -> None:
    setup = BALLBAR.parse_setup(block if end is None else {**block, "end_angle": end}, "test")
    poses = BALLBAR.trajectory(setup)
    assert poses.shape == (setup.samples, 4, 4)
    np.testing.assert_array_equal(poses[:, :3, :3], np.tile(np.eye(3), (setup.samples, 1, 1)))
    np.testing.assert_allclose(BALLBAR.evaluate(setup, poses, np.zeros(7)), 0.0, atol=1e-12)


@given(
    plane=st.sampled_from(["XY", "YZ", "ZX"]),
    radius=coordinate(0.05, 0.3),
    size=coordinate(1e-6, 1e-4),
    phase=coordinate(-math.pi, math.pi),
    samples=st.integers(8, 64),
)
def test_ballbar_table_ball_offset_gives_the_first_order_sinusoid(
    plane: str, radius: float, size: float, phase: float, samples: int
) -> None:
    """m(θ) = -δ·w(θ) + (δ·w⊥)² / (2L) + O(δ³/L²): amplitude |δ|, phase of δ."""
    block = {"label": "A", "table_ball": [0.1, -0.2, -0.9], "radius": radius, "plane": plane, "samples": samples}
    setup = BALLBAR.parse_setup(block, "t")
    u, v = np.array(setup.u), np.array(setup.v)
    delta = size * (math.cos(phase) * u + math.sin(phase) * v)
    errors = np.concatenate([[0.0], delta, np.zeros(3)])
    m = BALLBAR.evaluate(setup, BALLBAR.trajectory(setup), errors).ravel()
    theta = setup.angles()
    first_order = -size * np.cos(theta - phase)
    second_order = (size * np.sin(theta - phase)) ** 2 / (2 * radius)
    assert np.max(np.abs(m - first_order)) <= size**2 / (2 * radius) * (1 + 1e-6) + 1e-15
    np.testing.assert_allclose(m, first_order + second_order, rtol=0, atol=2 * size**3 / radius**2 + 1e-15)
    harmonic = 2 * np.mean(m * np.exp(-1j * theta))  # once-per-rev coefficient: -|δ| e^{-i phase}
    assert abs(harmonic + size * np.exp(-1j * phase)) <= size**2 / radius


def test_ballbar_arc_and_direction() -> None:
    base = {"label": "A", "table_ball": [0, 0, 0], "radius": "100 mm", "samples": 4}
    full = BALLBAR.parse_setup(base, "t")
    np.testing.assert_allclose(full.angles(), [0, math.pi / 2, math.pi, 3 * math.pi / 2])
    arc = BALLBAR.parse_setup({**base, "start_angle": "0 deg", "end_angle": "90 deg"}, "t")
    np.testing.assert_allclose(arc.angles(), np.linspace(0, math.pi / 2, 4))
    cw = BALLBAR.parse_setup({**base, "direction": "cw"}, "t")
    np.testing.assert_allclose(cw.angles(), [0, -math.pi / 2, -math.pi, -3 * math.pi / 2])
    zx = BALLBAR.parse_setup({**base, "plane": "ZX", "tool_ball": [0, 0, "50 mm"]}, "t")
    np.testing.assert_allclose(BALLBAR.trajectory(zx)[1, :3, 3], [0.1, 0, -0.05], atol=1e-15)


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"colour": "red"}, ConfigError, r"^t: colour: unknown key 'colour'; accepted: label, table_ball, "),
        ({"radius": "150 deg"}, UnitError, r"^t: radius: 'deg' is not a unit of length \('deg' is a unit of angle\)"),
        ({"radius": "-1 mm"}, UnitError, r"^t: radius: expected a positive length, got '-1 mm'"),
        ({"plane": "XZ"}, ConfigError, r"^t: plane: expected one of XY, YZ, ZX, got 'XZ'"),
        ({"normal": [0, 0, 1]}, ConfigError, r"^t: normal: give either 'plane' or 'normal', not both"),
        ({"samples": 2}, ConfigError, r"^t: samples: expected a whole number >= 3, got 2"),
        ({"end_angle": 360}, UnitError, r"^t: end_angle: angle 360 rad is more than one turn; .* like '90 deg'"),
        ({"table_ball": [0, 0]}, ConfigError, r"^t: table_ball: expected a list of 3 quantities \(length, length, length\)"),
        ({"table_ball": None}, ConfigError, r"^t: table_ball: expected a list of 3 quantities"),
        ({"label": "a b"}, ConfigError, r"^t: label: 'label' must be a non-empty name without spaces or commas"),
    ],
)
def test_ballbar_setup_errors(change: dict[str, Any], error: type[Exception], message: str) -> None:
    block = {"label": "A", "table_ball": [0, 0, 0], "radius": "150 mm", "plane": "XY", "samples": 51, **change}
    with pytest.raises(error, match=message):
        BALLBAR.parse_setup(block, "t")


def test_missing_setup_key() -> None:
    with pytest.raises(ConfigError, match=r"^t: radius: missing required key 'radius'$"):
        BALLBAR.parse_setup({"label": "A", "table_ball": [0, 0, 0], "samples": 51}, "t")


def test_instrument_options() -> None:
    setup = BALLBAR.parse_setup({"label": "A", "table_ball": [0, 0, 0], "radius": 0.1, "samples": 3}, "t")
    np.testing.assert_array_equal(Ballbar({"noise": "0.2 um"}, "e").noise(setup, np.zeros((3, 1))), np.full((3, 1), 0.2e-6))
    np.testing.assert_array_equal(BALLBAR.noise(setup, np.zeros((3, 1))), np.full((3, 1), 0.5e-6))
    with pytest.raises(ConfigError, match=r"^exp\.yaml: instruments\[0\]\.options\.nois: unknown key 'nois'; accepted: noise$"):
        Ballbar({"nois": "1 um"}, "exp.yaml: instruments[0].options")
    with pytest.raises(UnitError, match=r"^e: noise: 'ppm' is not a unit of length"):
        Ballbar({"noise": "1 ppm"}, "e")
    with pytest.raises(UnitError, match=r"^e: noise: expected a length >= 0 m, got '-1 um'"):
        Ballbar({"noise": "-1 um"}, "e")


# --- laser interferometer ---------------------------------------------------------------------


def test_interferometer_runs_and_cosine_error() -> None:
    block = {"label": "X", "start": [0, 0, 0], "direction": [2, 0, 0], "length": "1 m", "samples": 3, "bidirectional": True}
    setup = INTERFEROMETER.parse_setup(block, "t")
    poses = INTERFEROMETER.trajectory(setup)
    assert setup.samples == 6 and poses.shape == (6, 4, 4)
    np.testing.assert_allclose(poses[:, 0, 3], [0, 0.5, 1, 1, 0.5, 0])
    tilt = 1e-3
    m = INTERFEROMETER.evaluate(setup, poses, np.array([tilt, 0, 0, 0])).ravel()
    np.testing.assert_allclose(m, poses[:, 0, 3] * math.cos(tilt), rtol=1e-14)
    m = INTERFEROMETER.evaluate(setup, poses, np.array([0, 0, 1e-6, 2e-6])).ravel()
    np.testing.assert_allclose(m, poses[:, 0, 3] * (1 + 2e-6) + 1e-6, rtol=1e-14)
    sigma = INTERFEROMETER.noise(setup, m[:, None])
    np.testing.assert_allclose(sigma.ravel(), 0.25e-6 * np.abs(m) + 1e-9)


def test_interferometer_direction_errors() -> None:
    with pytest.raises(ConfigError, match=r"^t: direction: expected a non-zero direction, got \[0, 0, 0\]$"):
        INTERFEROMETER.parse_setup({"label": "X", "start": [0, 0, 0], "direction": [0, 0, 0], "length": 1, "samples": 3}, "t")
    with pytest.raises(ConfigError, match=r"^t: bidirectional: expected true or false, got 'yes'$"):
        INTERFEROMETER.parse_setup(
            {"label": "X", "start": [0, 0, 0], "direction": [1, 0, 0], "length": 1, "samples": 3, "bidirectional": "yes"}, "t"
        )


@given(direction=directions)
def test_perpendicular_axes_are_right_handed(direction: list[float]) -> None:
    n = np.array(direction) / np.linalg.norm(direction)
    u, v = perpendicular_axes(n)
    np.testing.assert_allclose(np.column_stack([u, v, n]).T @ np.column_stack([u, v, n]), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.cross(u, v), n, atol=1e-12)


# --- laser tracker ----------------------------------------------------------------------------


def test_tracker_grid_and_points() -> None:
    grid = {"center": [0, 0, "-900 mm"], "size": [0.2, 0.4, 0], "shape": [2, 3, 1]}
    setup = TRACKER.parse_setup({"label": "C", "tracker_position": [2, 0, 0], "grid": grid}, "t")
    poses = TRACKER.trajectory(setup)
    assert setup.samples == 6
    np.testing.assert_allclose(poses[:3, :3, 3], [[-0.1, -0.2, -0.9], [0.1, -0.2, -0.9], [-0.1, 0.0, -0.9]])
    points = [[0, 0, 0], [0.1, 0, 0, "90 deg", 0, 0]]
    setup = TRACKER.parse_setup({"label": "C", "tracker_position": [2, 0, 0], "points": points}, "t")
    np.testing.assert_allclose(TRACKER.trajectory(setup)[1, :3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    readings = TRACKER.evaluate(setup, TRACKER.trajectory(setup), np.zeros(9))
    np.testing.assert_allclose(readings, [[-2, 0, 0], [-1.9, 0, 0]])
    np.testing.assert_allclose(TRACKER.noise(setup, readings), [[7.5e-6 + 6e-6] * 3, [7.5e-6 + 5.7e-6] * 3])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({}, r"^t: give the tool poses as exactly one of 'points' or 'grid'$"),
        ({"points": [[0, 0]]}, r"^t: points\[0\]: expected \[x, y, z\] or \[x, y, z, roll, pitch, yaw\], got \[0, 0\]$"),
        ({"grid": {"center": [0, 0, 0], "size": [1, 1, 1], "shape": [2, 0, 2]}}, r"^t: grid\.shape: expected a list of 3 whole numbers >= 1"),
        ({"grid": {"center": [0, 0, 0], "size": [1, 1, 1], "shape": [2, 2, 2], "step": 1}}, r"^t: grid\.step: unknown key 'step'"),
    ],
)
def test_tracker_setup_errors(change: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        TRACKER.parse_setup({"label": "C", "tracker_position": [2, 0, 0], **change}, "t")


# --- measurement files ------------------------------------------------------------------------


def simulated(instrument: Instrument[Any], block: dict[str, Any], seed: int) -> tuple[Any, np.ndarray]:
    setup = instrument.parse_setup(block, "t")
    rng = np.random.default_rng(seed)
    errors = np.array([rng.uniform(-1, 1) * p.tolerance for p in instrument.error_sources("s")])
    exact = instrument.evaluate(setup, instrument.trajectory(setup), errors)
    return setup, exact + rng.standard_normal(exact.shape) * instrument.noise(setup, exact)


BLOCKS = [
    (BALLBAR, {"label": "A", "table_ball": [0, 0, -0.9], "radius": "150 mm", "plane": "YZ", "samples": 51}),
    (
        INTERFEROMETER,
        {"label": "X", "start": [-0.19, 0, -0.9], "direction": [1, 0, 0], "length": 0.38, "samples": 11, "bidirectional": True},
    ),
    (
        TRACKER,
        {"label": "C", "tracker_position": [2, 0, -0.5], "grid": {"center": [0, 0, -0.9], "size": [0.38, 0.38, 0.76], "shape": [3, 3, 3]}},
    ),
]


@pytest.mark.parametrize(("instrument", "block"), BLOCKS, ids=[i.name for i, _ in BLOCKS])
def test_simulated_file_round_trip_is_exact(instrument: Instrument[Any], block: dict[str, Any], tmp_path: Path) -> None:
    setup, readings = simulated(instrument, block, seed=1)
    path = tmp_path / f"{setup.label}.csv"
    instrument.write(path, setup, readings)
    np.testing.assert_array_equal(instrument.read(path, setup), readings)
    text = path.read_text()
    assert text.startswith(f"# kincal simulated measurement\n# instrument: {instrument.name}\n# setup: {setup.label}\n# units: ")
    assert f"\nsample,{','.join(instrument.columns)}\n0," in text
    assert list(tmp_path.iterdir()) == [path]  # the temporary file is gone


@given(values=st.lists(st.floats(-5e-3, 5e-3, allow_nan=False), min_size=3, max_size=30))
def test_any_float_round_trips(values: list[float]) -> None:
    setup = BALLBAR.parse_setup({"label": "A", "table_ball": [0, 0, 0], "radius": 0.1, "samples": len(values)}, "t")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "a.csv"
        BALLBAR.write(path, setup, np.array(values)[:, None])
        assert BALLBAR.read(path, setup).ravel().tolist() == values


def test_measured_file_is_never_overwritten(tmp_path: Path) -> None:
    setup, readings = simulated(*BLOCKS[0], seed=2)
    path = tmp_path / "measured.csv"
    measured = "sample,radial\n" + "".join(f"{i},{float(v)!r}\n" for i, v in enumerate(readings.ravel()))
    path.write_text(measured)
    np.testing.assert_array_equal(BALLBAR.read(path, setup), readings)
    with pytest.raises(MeasurementFileError, match=rf"^{re.escape(str(path))}: refusing to overwrite a file kincal did not write"):
        BALLBAR.write(path, setup, readings)
    assert path.read_text() == measured
    simulated_path = tmp_path / "simulated.csv"
    BALLBAR.write(simulated_path, setup, readings)
    BALLBAR.write(simulated_path, setup, 0.5 * readings)  # a file kincal wrote may be replaced
    np.testing.assert_array_equal(BALLBAR.read(simulated_path, setup), 0.5 * readings)


def bad_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("# instrument: ballbar\n# units: radial=m\n" + body)
    return path


BALLBAR_SETUP = BALLBAR.parse_setup({"label": "A", "table_ball": [0, 0, 0], "radius": 0.1, "samples": 3}, "t")


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("sample\n0\n1\n2\n", r":3: missing column 'radial'; expected: sample,radial$"),
        ("sample,radial,temperature\n0,0,20\n", r":3: unexpected column 'temperature'; expected: sample,radial$"),
        ("sample,radial\n0,1e-6\n1,abc\n2,0\n", r":5: column 'radial': 'abc' is not a number$"),
        ("sample,radial\n0,1e-6\n1,0\n2,nan\n", r":6: column 'radial': 'nan' is not a finite number$"),
        ("sample,radial\n0,inf\n1,0\n2,0\n", r":4: column 'radial': 'inf' is not a finite number$"),
        ("sample,radial\n0,0\n1,0\n", r":5: column 'sample': the file has 2 samples, the set-up has 3$"),
        ("sample,radial\n0,0\n1,0\n2,0\n3,0\n", r":7: column 'sample': the file has 4 samples, the set-up has 3$"),
        ("sample,radial\n0,0\n1,0.006\n2,0\n", r":5: column 'radial': 0.006 m is beyond the instrument's measuring range ±0.005 m$"),
        ("sample,radial\n0,0\n2,0\n3,0\n", r":5: column 'sample': expected sample 1, got '2'$"),
        ("sample,radial\n0,0\n1\n2,0\n", r":5: row has 1 fields, the header has 2 \(sample,radial\)$"),
        ("", r":1: no header row; expected: sample,radial$"),
    ],
)
def test_bad_measurement_file(tmp_path: Path, body: str, message: str) -> None:
    path = bad_file(tmp_path, body)
    before = path.read_bytes()
    with pytest.raises(MeasurementFileError, match="^" + re.escape(str(path)) + message):
        BALLBAR.read(path, BALLBAR_SETUP)
    assert path.read_bytes() == before


def test_bad_measurement_file_comments(tmp_path: Path) -> None:
    path = tmp_path / "a.csv"
    path.write_text("# instrument: laser_tracker\nsample,radial\n0,0\n1,0\n2,0\n")
    message = r":1: the file is for instrument 'laser_tracker', the set-up is measured with 'ballbar'$"
    with pytest.raises(MeasurementFileError, match=message):
        BALLBAR.read(path, BALLBAR_SETUP)
    path.write_text("# units: radial=mm\nsample,radial\n0,0\n1,0\n2,0\n")
    with pytest.raises(MeasurementFileError, match=r":1: column 'radial': unit 'mm' given, values must be SI \(m\)$"):
        BALLBAR.read(path, BALLBAR_SETUP)
    with pytest.raises(MeasurementFileError, match=r"missing\.csv: cannot read the measurement file"):
        BALLBAR.read(tmp_path / "missing.csv", BALLBAR_SETUP)


def test_tracker_file_missing_column(tmp_path: Path) -> None:
    setup = TRACKER.parse_setup({"label": "C", "tracker_position": [2, 0, 0], "points": [[0, 0, 0]]}, "t")
    path = tmp_path / "c.csv"
    path.write_text("sample,x,y\n0,1,2\n")
    with pytest.raises(MeasurementFileError, match=r"c\.csv:1: missing column 'z'; expected: sample,x,y,z$"):
        TRACKER.read(path, setup)
    path.write_text("sample,z,y,x\n0,3,2,1\n")  # columns in any order
    np.testing.assert_array_equal(TRACKER.read(path, setup), [[1.0, 2.0, 3.0]])


# --- the R-test and the sphere probe (a sphere on the table read from the spindle) ---------------


def test_r_test_nest_is_three_orthogonal_cube_edges() -> None:
    n = R_TEST_4.directions
    np.testing.assert_allclose(n[:3] @ n[:3].T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(n[:3, 2], math.sqrt(1 / 3), atol=1e-15)
    assert math.degrees(math.acos(n[0, 2])) == pytest.approx(54.7356, abs=1e-4)
    np.testing.assert_array_equal(n[3], [0, 0, 1])
    assert R_TEST.columns == ("s1", "s2", "s3") and R_TEST_4.columns == ("s1", "s2", "s3", "s4") and RTest.reading_size == 3


@pytest.mark.parametrize("instrument", [R_TEST, SPHERE_PROBE], ids=["r_test", "sphere_probe"])
def test_sphere_setups_read_zero_at_their_commands(instrument: Instrument[Any]) -> None:
    """The commanded poses put the spindle point on the sphere with the set-up's tool axes: a tilt of 30 deg, a full turn of azimuth."""
    setup = instrument.parse_setup({"label": "S", "sphere": [0.1, 0, 0.06], "offset": [0, 0, -0.02], "tilt": "30 deg",
                                    "azimuth": ["0 deg", "360 deg"], "samples": 13}, "test")
    poses = instrument.poses(setup)
    phi = np.radians(np.arange(0.0, 361.0, 30.0))
    np.testing.assert_allclose(poses[:, :3, 2], np.column_stack([0.5 * np.cos(phi), 0.5 * np.sin(phi), np.full(13, math.cos(math.radians(30)))]),
                               atol=1e-15)
    np.testing.assert_allclose(poses[:, :3, 3] + poses[:, :3, 2] * -0.02, np.tile([0.1, 0, 0.06], (13, 1)), atol=1e-15)
    np.testing.assert_allclose(instrument.evaluate(setup, poses, np.zeros(6)), 0.0, atol=1e-15)
    # a sphere 10 µm off along base x reads, in the tool frame, R^T (10 µm, 0, 0)
    shifted = instrument.evaluate(setup, poses, np.array([10e-6, 0, 0, 0, 0, 0] if instrument is R_TEST else [0, 0, 0, 10e-6, 0, 0]))
    expected = np.einsum("nji,j->ni", poses[:, :3, :3], [10e-6, 0, 0])
    np.testing.assert_allclose(shifted, expected @ R_TEST.directions.T if instrument is R_TEST else expected, atol=1e-17)


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"axes": [[0, 0, 1]]}, ConfigError, r"^test: give the tool axes as exactly one of 'axes' \(a list of \[i, j, k\]\) or 'tilt'"),
        ({"tilt": None, "axes": [[0, 0, 0]]}, ConfigError, r"^test: axes\[0\]: a tool axis of zero length has no direction"),
        ({"tilt": "200 deg"}, ConfigError, r"^test: tilt: a tilt of 200 deg; expected 0 \.\. 180 deg"),
        ({"tilt": "30 mm"}, UnitError, r"^test: tilt: 'mm' is not a unit of angle"),
        ({"samples": 0}, ConfigError, r"^test: samples: expected a whole number >= 1, got 0"),
        ({"nest": [0, 0, 0]}, ConfigError, r"^test: nest: unknown key 'nest'; accepted: label, sphere, offset, tilt, azimuth, samples, axes$"),
    ],
)
def test_sphere_setup_errors(change: dict[str, Any], error: type[Exception], message: str) -> None:
    block = {"label": "S", "sphere": [0.1, 0, 0.06], "tilt": "30 deg", "samples": 4, **change}
    block = {k: v for k, v in block.items() if v is not None}
    with pytest.raises(error, match=message):
        R_TEST.parse_setup(block, "test")


def test_r_test_sensor_count_is_checked() -> None:
    with pytest.raises(ConfigError, match=r"^exp\.yaml: instruments\[0\]\.options\.sensors: an R-test nest has 3 or 4 sensors, got 5; accepted: 3, 4$"):
        RTest({"sensors": 5}, "exp.yaml: instruments[0].options")
