"""The report that ``kincal run`` and ``kincal identify`` write, parsed as HTML and checked against their ``results.json``.

The ISO 230-4 figures of ``results.json`` are recomputed independently from the measurement
files the run wrote (scipy's geometric circle fit), to 1e-9 m.
"""

from __future__ import annotations

import base64
import copy
import csv
import hashlib
import json
import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from conftest import MACHINES
from scipy.optimize import least_squares

from kincal.commands.cli import main
from kincal.report.html import report_html

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PAPER = MACHINES / "tsai_pkm" / "paper_experiment.yaml"


class Page(HTMLParser):
    """The report as sections (by the ``id`` of their ``h2``): their tables (rows of cell texts), images and text."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.sections: dict[str, dict] = {"top": self._section("")}
        self.titles: list[str] = []
        self._current = self.sections["top"]
        self._heading: list[str] | None = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None
        self.feed(text)

    @staticmethod
    def _section(title: str) -> dict:
        return {"title": title, "tables": [], "images": [], "text": []}

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        if tag == "h2":
            self._current = self._section("")
            self.sections[attributes.get("id", f"section{len(self.sections)}")] = self._current
            self._heading = []
        elif tag == "h1":
            self._heading = []
        elif tag == "table":
            self._current["tables"].append([])
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self._current["images"].append({"alt": attributes.get("alt", ""), "src": attributes.get("src", "")})

    def handle_endtag(self, tag):
        if tag in ("h1", "h2") and self._heading is not None:
            title = "".join(self._heading).strip()
            self.titles.append(title)
            if tag == "h2":
                self._current["title"] = title
            self._heading = None
        elif tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self._current["tables"][-1].append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._heading is not None:
            self._heading.append(data)
        if self._cell is not None:
            self._cell.append(data)
        self._current["text"].append(data)

    def text(self, section: str) -> str:
        return " ".join("".join(self.sections[section]["text"]).split())

    def titled(self, prefix: str) -> str:
        """The key of the section whose title starts with ``prefix``."""
        return next(key for key, section in self.sections.items() if section["title"].startswith(prefix))

    def row(self, section: str, first: str) -> list[str]:
        """The first row of the section's tables whose first cell is ``first``."""
        for table in self.sections[section]["tables"]:
            for row in table:
                if row and row[0] == first:
                    return row
        raise AssertionError(f"no row {first!r} in {section}")

    def pngs(self, section: str) -> list[bytes]:
        return [base64.b64decode(image["src"].split(",", 1)[1]) for image in self.sections[section]["images"]]


def read_radial(path: Path) -> np.ndarray:
    with path.open() as stream:
        return np.array([float(row["radial"]) for row in csv.DictReader(line for line in stream if not line.startswith("#"))])


def independent_iso(angles: np.ndarray, readings: np.ndarray, radius: float) -> dict:
    points = np.column_stack([(radius + readings) * np.cos(angles), (radius + readings) * np.sin(angles)])
    fit = least_squares(lambda x: np.hypot(points[:, 0] - x[0], points[:, 1] - x[1]) - x[2], [0.0, 0.0, radius],
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, x_scale=[1e-5, 1e-5, 1e-5])
    radii = np.hypot(points[:, 0] - fit.x[0], points[:, 1] - fit.x[1])
    return {"centre": fit.x[:2], "radius_deviation": fit.x[2] - radius, "G": np.ptp(radii), "F": np.ptp(readings), "radii": radii}


def near(cell: str, value: float, scale: float = 1e6) -> bool:
    """A table cell (4 significant digits) shows ``value · scale``."""
    return math.isclose(float(cell.split()[-1]), value * scale, rel_tol=1e-3, abs_tol=1e-9)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["run", str(PAPER), "--out", str(out)]) == 0
    return json.loads((out / "results.json").read_text()), Page((out / "report.html").read_text()), out


@pytest.fixture(scope="module")
def both_ways(tmp_path_factory):
    """The paper's experiment with circle A measured ccw and cw, datasheet noise; simulated, then identified from its files."""
    folder = tmp_path_factory.mktemp("both")
    text = PAPER.read_text().replace("machine: tsai_pkm", f"machine: {MACHINES / 'tsai_pkm' / 'tsai_pkm.yaml'}")
    text = text.replace("plane: XY, samples: 51}", "plane: XY, samples: 36, direction: both}").replace("noise: none", "noise: datasheet")
    experiment = folder / "both.yaml"
    experiment.write_text(text)
    assert main(["run", str(experiment), "--out", str(folder / "run")]) == 0
    assert main(["identify", str(experiment), "--measurements", str(folder / "run" / "measurements"), "--out", str(folder / "identify")]) == 0
    documents = {name: json.loads((folder / name / "results.json").read_text()) for name in ("run", "identify")}
    pages = {name: Page((folder / name / "report.html").read_text()) for name in ("run", "identify")}
    return documents, pages, folder


def test_the_paper_s_report_embeds_the_figures_the_issue_asks_for(paper):
    document, page, _ = paper
    for section in ("singular-values", "histogram", "radial", "parameters", "figure"):
        assert page.pngs(section) and all(png.startswith(PNG_MAGIC) for png in page.pngs(section)), section
    circles = [s["label"] for s in document["setups"] if "iso230_4" in s]
    assert circles == ["bb/A", "bb/B", "bb/C"]
    radial = page.sections["radial"]["images"]
    assert len(radial) == 3 and all(label in image["alt"] for label, image in zip(circles, radial))
    assert "true values" in page.sections["parameters"]["images"][0]["alt"]
    assert page.titles[:3] == ["tsai_pkm · kincal run", "What this calibration determined", "Summary"]
    assert {"ISO 230-4 circular tests", "Radial error", "Singular values of M", "Residual histogram", "Provenance"} <= set(page.titles)


def test_the_iso_table_shows_the_iso_figures_of_results_json(paper):
    document, page, _ = paper
    for setup in document["setups"]:
        iso = setup["iso230_4"]
        row = page.row("iso230-4", setup["label"])
        # set-up, plane, radius, samples, G, F, offset x, offset y, radius deviation (µm)
        assert row[1] == {"bb/A": "XY plane", "bb/B": "YZ plane", "bb/C": "ZX plane"}[setup["label"]] and row[2] == "150"
        assert int(row[3]) == 51
        assert near(row[4], iso["circular_deviation"]) and near(row[5], iso["radial_range"])
        assert near(row[6], iso["centre_offset"][0]) and near(row[7], iso["centre_offset"][1]) and near(row[8], iso["radius_deviation"])
        assert "hysteresis" not in iso  # one direction of travel
    assert page.row("iso230-4", "bb/A")[6].startswith("+X") and page.row("iso230-4", "bb/B")[7].startswith("+Z")


def test_results_json_iso_figures_match_an_independent_computation_from_the_written_files(paper):
    document, _, out = paper
    for setup in document["setups"]:
        circle, iso = setup["circle"], setup["iso230_4"]
        measured = read_radial(out / "measurements" / f"{setup['label'].replace('/', '_')}.csv")
        np.testing.assert_array_equal(measured, circle["measured"])
        truth = independent_iso(np.array(circle["angles"]), measured, circle["radius"])
        np.testing.assert_allclose(iso["centre_offset"], truth["centre"], rtol=0, atol=1e-9)
        assert iso["radius_deviation"] == pytest.approx(truth["radius_deviation"], abs=1e-9)
        assert iso["circular_deviation"] == pytest.approx(truth["G"], abs=1e-9)
        assert iso["radial_range"] == pytest.approx(truth["F"], abs=1e-12)
    # the paper's noise-free case: the model predicts every reading
    assert max(max(abs(m - p) for m, p in zip(s["circle"]["measured"], s["circle"]["predicted"])) for s in document["setups"]) < 1e-12


def test_the_parameters_table_and_its_flags_follow_results_json(paper):
    document, page, _ = paper
    header = page.sections["parameters"]["tables"][0][0]
    assert header[-2:] == ["true", "flags"]
    for entry in (e for e in document["error_sources"] if e["status"] == "kept"):
        row = next(r for r in page.sections["parameters"]["tables"][0] if len(r) > 1 and r[1] == entry["name"])
        scale = {"m": 1e6, "rad": 180 / math.pi}[entry["unit"]]
        assert near(row[3], entry["identified"], scale) and near(row[7], entry["true"], scale)
        flags, value, sigma = row[8], abs(entry["identified"]), entry["sigma"]
        assert ("not significant" in flags) == (value <= 2 * sigma) == (entry["significant"] is False)
        assert ("beyond tolerance" in flags) == (entry["source"] == "machine" and value - 2 * sigma > entry["tolerance"])
        assert flags == " ".join(entry["flags"])
    assert page.row("parameters", "33")[8] == ""  # back_torsion 0.05° is identified, within its 0.06° tolerance


def test_singular_values_are_those_of_the_weighted_scaled_m_and_the_figure_says_its_condition_number(paper):
    document, page, _ = paper
    values = document["singular_values"]
    assert values["columns"] == 43 and values["kept_columns"] == len(document["kept"]) == len(values["kept"])
    assert values["kept"][0] / values["kept"][-1] == pytest.approx(document["condition_number"], rel=1e-6)
    assert values["all"] == sorted(values["all"], reverse=True) and min(values["all"]) < 1e-10 * values["all"][0]  # pruned: null space
    assert "noise sigmas" in page.text("singular-values")


def test_provenance_names_every_input_with_its_sha256(paper):
    document, page, _ = paper
    provenance = document["provenance"]
    assert provenance["kincal_version"] == document["kincal_version"] and provenance["written"].endswith("+00:00")
    roles = {item["role"]: item for item in provenance["inputs"]}
    assert set(roles) == {"experiment", "machine", "urdf"}  # a simulation reads no measurement file
    for item in provenance["inputs"]:
        assert item["sha256"] == hashlib.sha256(Path(item["path"]).read_bytes()).hexdigest()
        assert page.row("provenance", item["role"])[1:] == [item["path"], str(item["bytes"]), item["sha256"]]
    assert provenance["command_line"] in page.text("provenance")


def test_both_directions_give_the_hysteresis_and_each_run_s_figures(both_ways):
    documents, pages, folder = both_ways
    setup = documents["run"]["setups"][0]
    iso, circle = setup["iso230_4"], setup["circle"]
    assert setup["samples"] == 72 and circle["directions"] == [1] * 36 + [-1] * 36
    measured = read_radial(folder / "run" / "measurements" / "bb_A.csv")
    truth = independent_iso(np.array(circle["angles"]), measured, circle["radius"])
    partner = np.mod(-np.arange(36), 36)  # the cw run's sample at -θ_k is the ccw one at θ_(36-k)
    hysteresis = np.max(np.abs(truth["radii"][:36] - truth["radii"][36:][partner]))
    assert iso["hysteresis"] == pytest.approx(hysteresis, abs=1e-9)
    assert 0.3e-6 < iso["hysteresis"] < 5e-6  # datasheet noise (σ = 0.5 µm) on a machine without reversal errors
    for name, run in (("ccw", slice(0, 36)), ("cw", slice(36, 72))):
        own = independent_iso(np.array(circle["angles"])[run], measured[run], circle["radius"])
        assert iso["by_direction"][name]["circular_deviation"] == pytest.approx(own["G"], abs=1e-9)
        np.testing.assert_allclose(iso["by_direction"][name]["centre_offset"], own["centre"], rtol=0, atol=1e-9)
    page = pages["run"]
    assert near(page.row("iso230-4", "bb/A")[9], iso["hysteresis"]) and page.row("iso230-4", "bb/B")[9] == "–"
    assert near(page.row("iso230-4", "bb/A cw")[4], iso["by_direction"]["cw"]["circular_deviation"])


def test_identify_on_measured_files_writes_the_same_report_without_true_values(both_ways):
    documents, pages, folder = both_ways
    measured, page = documents["identify"], pages["identify"]
    assert measured["simulated"] is False and all("true" not in e for e in measured["error_sources"])
    assert page.titles[1:3] == ["What this calibration determined", "Summary"] and "kincal identify" in page.titles[0]
    for section in ("singular-values", "histogram", "radial", "parameters"):
        assert all(png.startswith(PNG_MAGIC) for png in page.pngs(section)) and page.pngs(section), section
    assert len(page.sections["radial"]["images"]) == 3
    assert "true" not in page.sections["parameters"]["images"][0]["alt"]
    assert "true" not in page.sections["parameters"]["tables"][0][0]
    # the same readings give the same circle figures as the simulation's own run
    for simulated, read in zip(documents["run"]["setups"], measured["setups"]):
        assert read["iso230_4"]["circular_deviation"] == simulated["iso230_4"]["circular_deviation"]
        assert read["iso230_4"]["centre_offset"] == simulated["iso230_4"]["centre_offset"]
        assert read["iso230_4"].get("hysteresis") == simulated["iso230_4"].get("hysteresis")
    # the measured files are inputs, hashed
    inputs = {item["role"]: item for item in measured["provenance"]["inputs"]}
    assert {f"measurements bb/{label}" for label in "ABC"} <= set(inputs)
    path = Path(inputs["measurements bb/A"]["path"])
    assert path == folder / "run" / "measurements" / "bb_A.csv"
    assert inputs["measurements bb/A"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    # datasheet noise (σ = 0.5 µm): the residuals are the noise, which the set-up table states beside them
    component = measured["setups"][1]["components"][0]
    assert component["noise"] == pytest.approx(0.5e-6) and 0.3e-6 < component["rms_after"] < 0.7e-6


def test_names_with_markup_are_escaped_everywhere(paper):
    document = copy.deepcopy(paper[0])
    document["machine"] = "m<&>"
    document["setups"][0]["label"] = "bb/<&>"
    for sample in document["samples"][:51]:
        sample["setup"] = "bb/<&>"
    document["error_sources"][2]["name"] = "left<&>axial"
    document["warnings"] = ["look <&> here"]
    document["provenance"]["inputs"][0]["path"] = "data/<&>.yaml"
    html = report_html(document)
    assert "<&>" not in html and html.count("&lt;&amp;&gt;") >= 6
    page = Page(html)
    assert page.titles[0] == "m<&> · kincal run"
    assert page.row("iso230-4", "bb/<&>")[1] == "XY plane"
    assert page.row("setups", "bb/<&>")[1] == "ballbar"
    assert any(r[1] == "left<&>axial" for r in page.sections["parameters"]["tables"][0] if len(r) > 1)
    assert "bb/<&>" in page.sections["radial"]["images"][0]["alt"]
    assert page.row("provenance", "experiment")[1] == "data/<&>.yaml" and "look <&> here" in page.text(page.titled("Warnings"))


def test_per_axis_residuals_of_a_position_instrument():
    """A tracker's x, y, z residuals: the table of each column and one panel per axis."""
    rng = np.random.default_rng(3)
    residuals = rng.normal(0, [2e-6, 5e-6, 1e-6], (40, 3))
    components = [{"name": n, "kind": "length", "rms_before": 1e-4, "rms_after": float(np.sqrt(np.mean(residuals[:, i] ** 2))),
                   "max_after": float(np.abs(residuals[:, i]).max()), "noise": 2.5e-6} for i, n in enumerate("xyz")]
    document = {
        "machine": "tool", "command": "identify",
        "setups": [{"label": "lt/grid", "instrument": "laser_tracker", "samples": 40, "readings": 120, "residual_rms": 5e-6,
                    "residual_rms_before": 1e-4, "components": components}],
        "samples": [{"setup": "lt/grid", "sample": i, "before": 1e-4, "after": float(np.linalg.norm(r)), "residual": r.tolist()}
                    for i, r in enumerate(residuals)],
    }
    page = Page(report_html(document))
    for i, name in enumerate("xyz"):
        row = next(r for r in page.sections["axes"]["tables"][0] if r[:2] == ["lt/grid", name])
        assert row[2] == "µm" and near(row[4], components[i]["rms_after"]) and near(row[5], components[i]["max_after"]) and row[6] == "2.5"
    assert page.pngs("axes")[0].startswith(PNG_MAGIC) and page.pngs("histogram")[0].startswith(PNG_MAGIC)
    assert "iso230-4" not in page.sections and "radial" not in page.sections


def test_compensate_report_shows_every_strategy_s_residual_on_the_true_machine(paper, tmp_path):
    document, _, out = paper
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n0.05,0.02,-0.85\n", encoding="utf-8")
    report = tmp_path / "report"
    assert main(["compensate", str(PAPER), "--trajectory", str(trajectory), "--out", str(tmp_path / "commands.csv"),
                 "--extra", "back_torsion", "--report", str(report)]) == 0
    written = json.loads((report / "results.json").read_text())
    page = Page((report / "report.html").read_text())
    assert written["command"] == "compensate" and page.titles[0] == "tsai_pkm · kincal compensate"
    section = written["compensation"]
    assert section["strategy"] == "C" and [s["strategy"] for s in section["residuals"]] == ["none", "A", "B", "C"]
    assert {p["name"]: p["role"] for p in section["parameters"]}["back_torsion"] == "extended"
    for strategy in section["residuals"]:
        row = page.row("compensation", strategy["label"])
        for cell, circle in zip(row[1:4], ("bb/A", "bb/B", "bb/C")):
            pv, rms = cell.split(" / ")
            assert near(pv, strategy["circles"][circle]["peak_to_valley"]) and near(rms, strategy["circles"][circle]["rms"])
            assert strategy["circles"][circle]["peak_to_valley"] == pytest.approx(np.ptp(strategy["circles"][circle]["radial"]))
        assert near(row[5].split(" / ")[0], strategy["trajectory"]["position_rms"])
    # strategy C removes the torsion the NC does not model: the circles' residual falls by more than ten times
    none, c = section["residuals"][0], section["residuals"][3]
    assert c["circles"]["bb/B"]["rms"] < none["circles"]["bb/B"]["rms"] / 10
    images = page.sections["compensation"]["images"]
    assert [image["alt"].split("circle ")[1].split(" ")[0] for image in images] == ["bb/A", "bb/B", "bb/C"]
    assert all(png.startswith(PNG_MAGIC) for png in page.pngs("compensation"))
    # the identification's own sections are there too
    assert page.pngs("radial") and page.row("iso230-4", "bb/A")[4] == Page((out / "report.html").read_text()).row("iso230-4", "bb/A")[4]


def test_compensate_report_on_measured_files_says_the_residual_needs_the_true_machine(paper, tmp_path):
    _, _, out = paper
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n", encoding="utf-8")
    assert main(["compensate", str(PAPER), "--measurements", str(out / "measurements"), "--trajectory", str(trajectory),
                 "--out", str(tmp_path / "commands.csv"), "--report", str(tmp_path / "report")]) == 0
    written = json.loads((tmp_path / "report" / "results.json").read_text())
    assert written["compensation"]["residuals"] is None and written["simulated"] is False
    page = Page((tmp_path / "report" / "report.html").read_text())
    assert "needs the true machine" in page.text("compensation") and not page.sections["compensation"]["images"]
    assert page.row("compensation", "33")[1:3] == ["back_torsion", "0.05"]
    inputs = {item["role"]: Path(item["path"]) for item in written["provenance"]["inputs"]}
    assert inputs["measurements bb/C"] == out / "measurements" / "bb_C.csv"


def test_the_radial_plot_states_its_iso_figures_and_both_runs_are_told_apart(both_ways):
    from kincal.report.circle_figures import RUN_MARKERS, iso_text

    documents, _, folder = both_ways
    setup = documents["run"]["setups"][0]
    iso = setup["iso230_4"]
    text = iso_text(iso, ["+X", "+Y"], 1e6, "µm")
    x, y = (round(v * 1e6, 1) + 0.0 for v in iso["centre_offset"])
    assert text == (f"ISO 230-4: G {iso['circular_deviation'] * 1e6:.3g} µm · centre offset +X {x:+.1f}, +Y {y:+.1f} µm · "
                    f"H {iso['hysteresis'] * 1e6:.3g} µm")
    assert iso_text(documents["run"]["setups"][1]["iso230_4"], ["+Y", "+Z"], 1e6, "µm").count(" · ") == 1  # one direction: no H
    assert RUN_MARKERS[1][0] != RUN_MARKERS[-1][0]  # the cw run drawn over the ccw one leaves both visible
    html = (folder / "run" / "report.html").read_text()
    assert "bb/A: measured (markers) and predicted by the calibrated model (lines); counter-clockwise\n  blue circles and solid lines, clockwise orange crosses and dashed lines." in html
    assert "bb/B: measured (markers) and predicted by the calibrated model (lines).</figcaption>" in html
    assert "the dashed ring is zero, the least-squares circle itself" in html


def test_a_strategy_worse_than_none_is_said_in_words():
    from kincal.report.montecarlo_report import worse_than_none

    strategies = [{"strategy": s, "label": s, "validation_rms": {"median": m}} for s, m in (("none", 89.6e-6), ("A", 98.1e-6), ("B", 61e-6))]
    (line,) = worse_than_none(strategies, 1e6, "µm")
    assert line.startswith("A leaves more than the nominal NC (median RMS 98.1 against 89.6 µm): A sets the NC's own parameters")
    assert worse_than_none(strategies[::2], 1e6, "µm") == []


def test_the_design_report_shows_each_chosen_set_up_where_it_is():
    from kincal.report.plan_report import setup_text

    block = {"table_ball": [0.0, 0.05, -0.65], "tool_ball": [0.0, 0.0, 0.03], "radius": 0.15, "plane": "ZX", "samples": 51}
    assert setup_text(block) == "table ball (0, 50, -650) mm, tool ball (0, 0, 30) mm, radius 150 mm, plane ZX, 51 samples"


def test_compensate_polar_axes_are_the_machine_axes(tmp_path):
    """The compensation figures label the polar axis +Y/+Z as the identification's do (they said 0°, 45°, ...)."""
    from matplotlib.figure import Figure

    import kincal.report.plots as plots
    from kincal.compensation.residual_error import SetupResidual

    seen = {}
    original = Figure.add_subplot

    def spy(self, *args, **kwargs):
        axis = original(self, *args, **kwargs)
        seen.setdefault("axes", []).append(axis)
        return axis

    Figure.add_subplot = spy
    try:
        angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        curve = plots.Curve("none", "none", SetupResidual("bb/B", angles, 1e-5 * np.cos(angles)[:, None]))
        plots.radial_error_figure([curve], "t", ((0, 1, 0), (0, 0, 1)))
    finally:
        Figure.add_subplot = original
    polar, flat = seen["axes"]
    assert [t.get_text() for t in polar.get_xticklabels()] == ["+Y", "+Z", "-Y", "-Z"]
    assert flat.get_xlabel() == "θ (deg), from +Y towards +Z"
    legend = flat.get_legend()
    assert legend.get_bbox_to_anchor().transformed(flat.transAxes.inverted()).y1 < 0.0  # under the axes, over no curve
