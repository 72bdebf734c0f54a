"""The HTML report is written from a ``kincal-results`` document (version 2) alone."""

from __future__ import annotations

import base64
import copy
import math
import re

import numpy as np
import pytest

from kincal.report.figures import residual_figure_png
from kincal.report.html import display, report_html

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DEG = math.pi / 180


def _stats(values, angles=None):
    values = np.asarray(values, dtype=float)
    out = {"rms": float(np.sqrt(np.mean(values**2))), "max": float(values.max()), "count": int(values.size), "angle_rms": None, "angle_max": None}
    if angles is not None:
        angles = np.asarray(angles, dtype=float)
        out.update(angle_rms=float(np.sqrt(np.mean(angles**2))), angle_max=float(angles.max()))
    return out


def _es(name, index, source, unit, tolerance, status, identified=None, sigma=None, **extra):
    entry = {"name": name, "index": index, "source": source, "unit": unit, "tolerance": tolerance, "status": status,
             "identified": identified, "sigma": sigma, "identified_linear": identified, "nc": source == "machine",
             "preferred": False, "meaning": f"the {name.replace('_', ' ')}"}
    entry.update(extra)
    return entry


def pkm_document() -> dict:
    """``kincal run`` of the paper's experiment: 3 ball-bar circles, simulated truth, no validation."""
    rng = np.random.default_rng(0)
    setups, samples = [], []
    for k, label in enumerate(("bb/A", "bb/B", "bb/C")):
        theta = np.linspace(0, 2 * np.pi, 51, endpoint=False)
        before = np.abs((40e-6 + 12e-6 * k) * np.sin(theta + k) + 15e-6 * np.cos(2 * theta) + 5e-6)
        after = np.abs(rng.normal(0, 0.3e-6, theta.size))
        samples += [{"setup": label, "sample": i, "line": None, "before": float(b), "after": float(a),
                     "angle_before": None, "angle_after": None, "rejected": False} for i, (b, a) in enumerate(zip(before, after))]
        setups.append({"label": label, "instrument": "ballbar", "samples": 51, "readings": 51,
                       "residual_rms": float(np.sqrt(np.mean(after**2))), "residual_rms_before": float(np.sqrt(np.mean(before**2)))})
    before = [s["before"] for s in samples]
    after = [s["after"] for s in samples]
    error_sources = [
        _es("left_ground_y", 1, "machine", "m", 7e-5, "kept", 1.2e-7, 3.1e-7, true=0.0),
        _es("left_ground_z", 2, "machine", "m", 7e-5, "correlated", true=0.0,
            reason="orthogonal part 1.7e-06 < 0.001: its effect is that of bb_table_ball_y (-1.02), right_ground_y (+1.17)",
            merged_into={"bb_table_ball_y": -1.0199, "right_ground_y": 1.1702}),
        _es("left_ground_axial", 3, "machine", "m", 7e-5, "kept", 5e-5, 2.2e-8, true=5e-5, preferred=True),
        _es("back_ground_axial", 7, "machine", "m", 7e-5, "kept", 6e-5, 2.5e-8, true=6e-5, preferred=True),
        _es("left_platform_1", 16, "machine", "m", 7e-5, "unobservable", true=0.0,
            reason="largest effect 2.1e-09 m < 1/100 of the largest ES effect (ball bar cannot see it)"),
        _es("right_bend_x", 22, "machine", "rad", 1.75e-4, "kept", 0.01 * DEG, 3.2e-9, true=0.01 * DEG, preferred=True),
        _es("back_torsion", 33, "machine", "rad", 8.7e-4, "kept", 0.05 * DEG, 1.3e-9, true=0.05 * DEG, preferred=True),
        _es("bb_length", 37, "bb", "m", 2e-6, "kept", -1.8e-11, 5e-11, true=0.0),
        _es("bb_scale", 38, "bb", "1", 5e-6, "kept", 2e-6, 1e-7, true=2e-6),
        _es("bb_tool_ball_x", 41, "bb", "m", 1e-5, "correlated", true=0.0,
            reason="orthogonal part 1.5e-16 < 0.001: its effect is that of bb_table_ball_x (-1)", merged_into={"bb_table_ball_x": -1.0}),
    ]
    return {
        "schema": "kincal-results", "schema_version": 3, "kincal_version": "0.1.0", "command": "run",
        "experiment": "machines/tsai_pkm/paper_experiment.yaml", "machine": "tsai_pkm", "simulated": True,
        "measurement_count": 153, "sample_count": 153,
        "eij": {"method": "grid", "grid_nodes": 252, "interpolation": "cubic",
                "interpolation_error": {"max_abs": 2.2e-3, "max_relative": 1.5e-3, "control_poses": 100}},
        "pruning": {"observability_ratio": 0.01, "correlation_tolerance": 0.001, "scale_by_tolerance": False, "kept_condition_number": 1765.0},
        "fit": {"parameters": "full", "solver": "nonlinear", "iterations": 5, "loss": "linear", "outlier_k": 3.0, "robust_scale": None,
                "select": "none", "correlation_tolerance": 0.001, "selection": None},
        "kept": [e["name"] for e in error_sources if e["status"] == "kept"],
        "residual_rms": 3e-7, "residual_rms_linear": 3.1e-7, "residual_variance": 1.02, "residual_ratio": 1.01,
        "condition_number": 5556.9, "observability": {"O1": 2.2, "O2": 1.8e-4, "O3": 0.41, "O4": 7.4e-5, "O5": 0.13},
        "residuals": {"training": {"before": _stats(before), "after": _stats(after)}},
        "setups": setups, "samples": samples, "error_sources": error_sources, "warnings": [],
        "timings": {"graph": 0.065, "measurements": 0.042, "eij": 0.379, "solve": 0.242},
    }


def serial_document() -> dict:
    """``kincal calibrate`` of a TIAGo arm under motion capture: validation, cross-validation, rejected rows, warnings."""
    rng = np.random.default_rng(1)
    n = 37
    before = np.abs(rng.normal(3.4e-3, 1.0e-3, n))
    after = np.abs(rng.normal(1.6e-3, 0.5e-3, n))
    after[[5, 20]] = [9.5e-3, 8.1e-3]
    samples = [{"setup": "mocap", "sample": i, "line": i + 4, "before": float(b), "after": float(a), "angle_before": None,
                "angle_after": None, "rejected": i in (5, 20)} for i, (b, a) in enumerate(zip(before, after))]
    error_sources = [
        _es("instrument_x", 0, "instrument", "m", 1e-3, "kept", 1.25e-3, 2e-4),
        _es("instrument_rz", 5, "instrument", "rad", 1e-2, "kept", -2.1e-3, 3e-4),
        _es("target_y", 7, "target", "m", 1e-3, "kept", 5e-5, 1e-5),
        _es("arm_2_joint_offset", 14, "machine", "rad", 1e-2, "kept", 4.4e-3, 6e-4, joint="arm_2_joint", component="offset"),
        _es("arm_3_joint_y", 18, "machine", "m", 1e-3, "correlated", reason="orthogonal part 2e-4 < 0.001: its effect is that of target_y (+1)",
            merged_into={"target_y": 1.0}),
        _es("arm_7_joint_offset", 40, "machine", "rad", 1e-2, "unobservable", reason="no reading sees a rotation about the tool axis"),
        _es("torso_lift_joint_z", 9, "machine", "m", 1e-3, "excluded", reason="not in the 'full' parameter set"),
    ]
    cv = {"folds": 5, "seed": 0, "results": {
        "none": {"label": "registration only", "rms": 3.76e-3, "max": 7.1e-3, "train_rms": 3.37e-3, "kept": [9] * 5, "tolerances": [1e-3] * 5},
        "offsets": {"label": "joint offsets", "rms": 3.61e-3, "max": 6.9e-3, "train_rms": 2.88e-3, "kept": [14] * 5, "tolerances": [1e-3] * 5},
        "full": {"label": "full geometry", "rms": 4.27e-3, "max": 9.9e-3, "train_rms": 1.59e-3, "kept": [31, 33, 33, 32, 33], "tolerances": [1e-3] * 5},
    }}
    return {
        "schema": "kincal-results", "schema_version": 3, "kincal_version": "0.1.0", "command": "calibrate", "experiment": None,
        "machine": "tiago", "simulated": False, "measurement_count": 3 * n, "sample_count": n,
        "eij": {"method": "exact", "grid_nodes": 0, "interpolation": None, "interpolation_error": None},
        "pruning": {"observability_ratio": 0.01, "correlation_tolerance": 0.001, "scale_by_tolerance": False, "kept_condition_number": 88.0},
        "fit": {"parameters": "full", "solver": "nonlinear", "iterations": 9, "loss": "huber", "outlier_k": 3.0, "robust_scale": 1.2,
                "select": "none", "correlation_tolerance": 0.001, "selection": None},
        "kept": [e["name"] for e in error_sources if e["status"] == "kept"],
        "residual_rms": 1.6e-3, "residual_rms_linear": 1.7e-3, "residual_variance": 64.0, "residual_ratio": 8.0, "condition_number": None,
        "observability": {},
        "residuals": {
            "training": {"before": _stats(before), "after": _stats(after)},
            "validation": {"source": "held_out.csv", "before": _stats(before[:20] * 1.3), "after": _stats(after[:20] * 1.9)},
            "cross_validation": cv,
        },
        "setups": [{"label": "mocap", "instrument": "motion_capture", "samples": n, "readings": 3 * n,
                    "residual_rms": float(np.sqrt(np.mean(after**2))), "residual_rms_before": float(np.sqrt(np.mean(before**2)))}],
        "samples": samples, "error_sources": error_sources,
        "warnings": ["2 rows rejected by the huber loss (file lines 9, 24)", "residual ratio s = 8: the noise <script>alert(1)</script> is too small"],
        "timings": {"read": 0.01, "registration": 0.02, "identify": 0.4, "cross_validation": 2.1},
        "serial": {
            "urdf": "tiago.urdf", "measurements": "train.csv", "root": "base_footprint", "tip": "wrist_ft_tool_link",
            "chain": ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)], "readings": "position",
            "identifiable": {"theoretical": 33, "formula": "4R + 2P + 3", "revolute": 7, "prismatic": 1, "generic": 33, "kept": 33},
            "instrument_pose": {"xyz": [1.2, -0.3, 0.05], "rpy": [0.0, 0.01, 1.57]},
            "target_pose": {"xyz": [0.0, 0.02, 0.11], "rpy": [0.0, 0.0, 0.0]},
        },
    }


def headings(page: str) -> list[str]:
    return [re.sub(r"<[^>]+>", "", h).strip() for h in re.findall(r"<h[12][^>]*>(.*?)</h[12]>", page, flags=re.S)]


def row_cells(page: str, first_cell: str) -> list[str]:
    """The text of the cells of the first table row whose first cell is ``first_cell``."""
    for row in re.findall(r"<tr[^>]*>(.*?)</tr>", page, flags=re.S):
        cells = [re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", row, flags=re.S)]
        if first_cell in cells[:2]:
            return cells
    raise AssertionError(f"no row {first_cell!r}")


def inline_png(page: str) -> bytes:
    """The first inline PNG of the page (the residual figure)."""
    data = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)[0]
    return base64.b64decode(data)


@pytest.fixture(scope="module")
def pkm_page() -> str:
    return report_html(pkm_document())


@pytest.fixture(scope="module")
def serial_page() -> str:
    return report_html(serial_document())


@pytest.mark.parametrize(("value", "unit", "expected"), [
    (5e-5, "m", (50.0, "µm")), (0.01 * DEG, "rad", (0.01, "deg")), (2e-6, "1", (2.0, "ppm")), (2e-6, "ratio", (2.0, "ppm")),
    (3e-6, "m/m", (3.0, "µm/m")), (3e-6, "m/m^2", (3.0, "µm/m²")), (5e-5, "rad/m", (50.0, "µrad/m")),
    (1e-5, "m/rad", (0.17453292519943295, "µm/deg")), (7.0, "N", (7.0, "N")), (0.5, "1/m", (5e5, "ppm/m")),
])
def test_display_converts_si_to_the_units_a_person_reads(value, unit, expected):
    shown, label = display(value, unit)
    assert label == expected[1]
    assert shown == pytest.approx(expected[0])
    assert display(None, unit) == (None, expected[1])


def test_pkm_report_has_every_section_in_order_and_no_optional_one(pkm_page):
    assert headings(pkm_page) == ["tsai_pkm · kincal run", "What this calibration determined", "Summary", "Residuals", "Residual per sample", "Set-ups",
                                  "Identified parameters", "Pruned parameters", "Timings"]
    assert "Warnings" not in pkm_page and "Cross-validation" not in pkm_page and "Serial chain" not in pkm_page
    assert "validation" not in row_cells(pkm_page, "training")[0]
    assert "machines/tsai_pkm/paper_experiment.yaml" in pkm_page
    assert "1 when the noise model is right" in pkm_page and "s = 1.01" in pkm_page
    assert "153 scalar readings in 153 samples from 3 set-ups" in pkm_page


def test_pkm_report_shows_parameters_in_display_units(pkm_page):
    # index, name, source, value, sigma, unit, tolerance, true, flags
    assert row_cells(pkm_page, "left_ground_axial")[2:] == ["machine", "50", "0.022", "µm", "70", "50", ""]
    assert row_cells(pkm_page, "left_ground_y")[-1] == "not significant"  # 0.12 ± 0.31 µm
    assert row_cells(pkm_page, "back_torsion")[3:6] == ["0.05", "7.45e-8", "deg"]
    assert row_cells(pkm_page, "bb_scale")[3:7] == ["2", "0.1", "ppm", "5"]
    correlated = row_cells(pkm_page, "left_ground_z")
    assert correlated[2] == "correlated" and "bb_table_ball_y (-1.02), right_ground_y (+1.17)" in correlated[4]
    assert row_cells(pkm_page, "left_platform_1")[2] == "unobservable"
    # the ball-bar residuals are tens of µm: the tables are in µm
    assert "position (µm)" in pkm_page and "RMS before (µm)" in pkm_page
    training = row_cells(pkm_page, "training")
    assert training[1] == "153" and 10 < float(training[2]) < 60 and 0.1 < float(training[3]) < 1
    assert row_cells(pkm_page, "bb/B")[1:4] == ["ballbar", "51", "51"]
    assert "mrad" not in pkm_page  # no orientation readings


def test_figure_is_an_inline_png(pkm_page, serial_page):
    for page in (pkm_page, serial_page):
        assert inline_png(page).startswith(PNG_MAGIC)
    assert residual_figure_png({"samples": []}) is None


def test_serial_report_shows_validation_cross_validation_warnings_and_chain(serial_page):
    titles = headings(serial_page)
    assert titles == ["tiago · kincal calibrate", "What this calibration determined", "Summary", "Warnings (2)", "Residuals", "Cross-validation", "Residual per sample",
                      "Set-ups", "Identified parameters", "Pruned parameters", "Serial chain", "Timings"]
    # warnings come first, and a document's markup is text, never markup
    assert serial_page.index("Warnings (2)") < serial_page.index("Residuals")
    assert "<script>" not in serial_page and "&lt;script&gt;alert(1)&lt;/script&gt;" in serial_page
    # millimetre residuals are shown in mm
    assert "position (mm)" in serial_page
    validation = row_cells(serial_page, "held-out (held_out.csv)")
    assert validation[1] == "20" and float(validation[3]) > 1
    assert row_cells(serial_page, "full geometry")[1:] == ["4.27", "9.9", "1.59", "31–33"]
    assert row_cells(serial_page, "joint offsets")[-1] == "14"
    assert "predicts best (lowest held-out RMS): <b>joint offsets</b>" in serial_page
    assert row_cells(serial_page, "mocap")[4] == "2"  # rejected samples of the set-up
    assert "2 samples rejected by the robust loss" in serial_page and "loss huber" in serial_page
    assert row_cells(serial_page, "instrument_x")[3:6] == ["1250", "200", "µm"]
    assert row_cells(serial_page, "torso_lift_joint_z")[2:4] == ["excluded", "not in the &#39;full&#39; parameter set"]
    assert "<code>base_footprint</code> → <code>wrist_ft_tool_link</code>: 8 moving joints" in serial_page
    assert "7 revolute, 1 prismatic" in serial_page and "theory 4R + 2P + 3 = 33" in serial_page
    assert row_cells(serial_page, "instrument → base_footprint")[1] == "+1.200000  -0.300000  +0.050000"
    assert "true" not in [c.lower() for c in row_cells(serial_page, "#")]  # measured data: no true column


def test_orientation_columns_in_mrad_and_the_tolerance_selection():
    document = serial_document()
    for stats in document["residuals"]["training"].values():
        stats.update(angle_rms=2e-3, angle_max=5e-3)
    document["fit"].update(select="cv", correlation_tolerance=0.01, selection={"0.001": 3.9e-3, "0.01": 3.49e-3})
    page = report_html(document)
    assert "correlation tolerance 0.01 (chosen by cross-validation; score per tolerance: 0.001: 0.0039, 0.01: 0.00349)" in page
    assert "orientation (mrad)" in page
    assert row_cells(page, "training")[-4:-2] == ["2", "2"] and row_cells(page, "training")[-1] == "5"


def test_a_minimal_document_renders_without_its_optional_sections():
    page = report_html({"machine": "m<1>", "command": "identify"})
    assert "m&lt;1&gt;" in page
    assert headings(page) == ["m&lt;1&gt; · kincal identify", "Summary", "Residuals", "Identified parameters", "Pruned parameters"]
    assert "data:image/png" not in page
    document = copy.deepcopy(pkm_document())
    del document["residuals"]["training"]["before"], document["setups"], document["timings"]
    page = report_html(document)
    assert "Set-ups" not in page and "Timings" not in page and row_cells(page, "training")[2] == "–"
