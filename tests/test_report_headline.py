"""What a calibration determined: flags that never contradict, the registration apart, the headline's counts.

On the two cases of issue 20: the paper's experiment with datasheet noise (ES 7, 28, 29, 39 were
flagged both "beyond tolerance" and "within 2σ of 0") and the TIAGo motion-capture data (31 of
33 rows, the registration among them, were flagged "beyond tolerance"). Every count is checked
against one made here from ``results.json``'s values, not from its flags.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import re

import pytest
from conftest import DATASETS, MACHINES, needs_datasets
from test_report_html import pkm_document, serial_document

from kincal.commands.cli import main
from kincal.report.headline import BEYOND_TOLERANCE, FLAGS, NOT_SIGNIFICANT, headline, headline_lines, parameter_flags
from kincal.report.html import report_html

PAPER = MACHINES / "tsai_pkm" / "paper_experiment.yaml"
TIAGO = DATASETS / "tiago-mocap"


def command(arguments: list[str], out) -> tuple[dict, str, str]:
    """``kincal ARGUMENTS --out OUT``: its results.json, report.html and standard output."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(io.StringIO()):
        assert main([*arguments, "--out", str(out)]) == 0
    return json.loads((out / "results.json").read_text()), (out / "report.html").read_text(), printed.getvalue()


@pytest.fixture(scope="module")
def noisy_paper(tmp_path_factory):
    return command(["run", str(PAPER), "--noise", "datasheet", "--seed", "1"], tmp_path_factory.mktemp("noisy"))


@pytest.fixture(scope="module")
def tiago(tmp_path_factory):
    return command(["calibrate", str(TIAGO / "tiago.urdf"), str(TIAGO / "train.csv"), "--tip", "wrist_ft_tool_link"],
                   tmp_path_factory.mktemp("tiago"))


def independent_count(document: dict) -> dict[str, dict[str, list[int]]]:
    """Per group (``machine``, each instrument label): the ES numbers significant, not significant, beyond tolerance."""
    groups: dict[str, dict[str, list[int]]] = {}
    for e in document["error_sources"]:
        if e["status"] != "kept":
            continue
        group = groups.setdefault(e["source"], {"significant": [], "not significant": [], "beyond tolerance": []})
        told = abs(e["identified"]) > 2 * e["sigma"]
        group["significant" if told else "not significant"].append(e["index"])
        if e["source"] == "machine" and abs(e["identified"]) - 2 * e["sigma"] > e["tolerance"]:
            group["beyond tolerance"].append(e["index"])
    return groups


def first_section(page: str) -> str:
    """The text of the page from its first ``h2`` to its second, tags removed."""
    start = page.index("<h2")
    end = page.index("<h2", start + 1)
    return " ".join(re.sub(r"<[^>]+>", " ", page[start:end]).replace("&gt;", ">").split())


def case(request, name):
    return request.getfixturevalue(name)


CASES = ["noisy_paper", pytest.param("tiago", marks=needs_datasets)]


@pytest.mark.parametrize("name", CASES)
def test_no_parameter_carries_contradicting_flags(request, name):
    document, _, _ = case(request, name)
    kept = [e for e in document["error_sources"] if e["status"] == "kept"]
    assert kept
    for e in kept:
        value, sigma = abs(e["identified"]), e["sigma"]
        assert set(e["flags"]) <= set(FLAGS) and len(e["flags"]) <= 1, e["name"]
        assert e["significant"] is (value > 2 * sigma)
        assert (NOT_SIGNIFICANT in e["flags"]) is (value <= 2 * sigma)
        assert (BEYOND_TOLERANCE in e["flags"]) is (e["source"] == "machine" and value - 2 * sigma > e["tolerance"])
        assert parameter_flags(e) == (e["significant"], e["flags"])
    for e in (e for e in document["error_sources"] if e["status"] != "kept"):
        assert e["significant"] is None and e["flags"] == []


def test_the_noisy_paper_run_s_contradicting_rows_are_now_not_significant(noisy_paper):
    document, page, _ = noisy_paper
    rows = {e["index"]: e for e in document["error_sources"]}
    for index in (7, 28, 29, 39):  # were "beyond tolerance" and "within 2σ of 0" at once
        assert rows[index]["flags"] == [NOT_SIGNIFICANT]
    assert abs(rows[28]["identified"]) > rows[28]["tolerance"]  # 58 µm against 20 µm, but 1.5 σ from zero
    assert not any(BEYOND_TOLERANCE in e["flags"] for e in document["error_sources"])
    counts = independent_count(document)
    assert counts["machine"]["significant"] == [22, 33]  # right_bend_x (2.3 σ) and back_torsion (17 σ)
    assert counts["bb"]["significant"] == []
    assert "beyond tolerance</span>" not in page and "not significant</span>" in page
    # the terminal's table: the same flags, the ball bar's own ES under their heading
    _, _, printed = noisy_paper
    table = printed.splitlines()
    rows = {int(line.split()[0]): line for line in table if re.match(r"^ +\d+  [a-z_]+ ", line)}
    assert rows[28].endswith("  not significant") and not rows[33].endswith("significant")
    heading = table.index("  registration of the instrument bb (never judged against a tolerance):")
    assert table.index(rows[33]) < heading < table.index(rows[37])


@needs_datasets
def test_the_tiago_registration_is_grouped_apart_and_never_beyond_tolerance(tiago):
    document, page, _ = tiago
    registration = [e for e in document["error_sources"] if e["source"] != "machine" and e["status"] == "kept"]
    assert {e["source"] for e in registration} == {"mocap"} and len(registration) == 9
    far = [e["name"] for e in registration if abs(e["identified"]) - 2 * e["sigma"] > e["tolerance"]]
    assert "mocap_instrument_x" in far  # 6.1 mm ± 0.64 mm against its 1 mm: registration, not a machine error
    assert not any(BEYOND_TOLERANCE in e["flags"] for e in registration)
    parameters = page[page.index('id="parameters"'):page.index('id="pruned"')]
    group = parameters.index("registration of the instrument mocap")
    machine_rows, registration_rows = parameters[:group], parameters[group:]
    assert all(f">{e['name']}<" in registration_rows and f">{e['name']}<" not in machine_rows for e in registration)
    assert "beyond tolerance</span>" not in registration_rows and "beyond tolerance</span>" in machine_rows


@pytest.mark.parametrize("name", CASES)
def test_the_headline_counts_equal_an_independent_count_and_open_the_report_and_the_terminal(request, name):
    document, page, printed = case(request, name)
    counts = independent_count(document)
    summary = headline(document)
    machine = counts.pop("machine")
    assert [e["index"] for e in summary.machine.significant] == machine["significant"]
    assert [e["index"] for e in summary.machine.not_significant] == machine["not significant"]
    assert [e["index"] for e in summary.machine.beyond] == machine["beyond tolerance"]
    assert {g.label: [e["index"] for e in g.significant] for g in summary.registration} == {k: v["significant"] for k, v in counts.items()}
    assert all(g.beyond == [] for g in summary.registration)
    assert summary.machine.pruned == sum(e["source"] == "machine" and e["status"] in ("unobservable", "correlated")
                                         for e in document["error_sources"])

    section = first_section(page)
    assert section.startswith("What this calibration determined")
    kept = len(machine["significant"]) + len(machine["not significant"])
    assert f"Machine : {kept} error sources identified" in section
    assert f"{len(machine['significant'])} significant (|value| > 2σ" in section
    assert f"{len(machine['not significant'])} not significant (|value| ≤ 2σ" in section
    assert f"{len(machine['beyond tolerance'])} beyond tolerance (|value| − 2σ > tolerance)" in section
    for label, group in counts.items():
        registration = section[section.index(f"Registration of the instrument {label}"):]
        assert f"{len(group['significant'])} significant" in registration and f"{len(group['not significant'])} not significant" in registration

    lines = printed.splitlines()
    assert lines[0] == "what this calibration determined:"
    assert lines[1] == f"  machine: {kept} error sources identified ({summary.machine.pruned} pruned)"
    assert lines[2].startswith(f"    {len(machine['significant'])} significant (|v| > 2σ): ES {', '.join(map(str, machine['significant']))}")
    assert lines[3].startswith(f"    {len(machine['not significant'])} not significant")
    assert lines[4].startswith(f"    {len(machine['beyond tolerance'])} beyond tolerance")
    assert headline_lines(document) == lines[:len(headline_lines(document))]


def test_the_noisy_paper_headline_gives_the_training_residual_in_micrometres(noisy_paper):
    document, page, printed = noisy_paper
    after, before = (document["residuals"]["training"][k]["rms"] for k in ("after", "before"))
    assert 0.2e-6 < after < 1e-6 and before > 10e-6  # datasheet noise: about 0.4 µm left of 14 µm
    section = first_section(page)
    assert re.search(rf"training samples {after * 1e6:.4g} {before * 1e6:.4g} .*on the samples the fit used", section)
    assert "RMS per sample (µm)" in section
    assert f"    training samples: {after * 1e6:.4g} µm after calibration, {before * 1e6:.4g} µm before (registration only)" in printed
    assert [f.label for f in headline(document).accuracy] == ["training samples"]  # no held-out set, no compensation
    assert "No held-out samples: the accuracy on poses the fit did not use is not measured" in section


@needs_datasets
def test_the_tiago_headline_gives_the_cross_validated_accuracy_in_millimetres(tiago):
    document, page, printed = tiago
    choice = document["fit"]["choice"]
    held_out, registration_only = choice["scores"][choice["chosen"]], choice["scores"]["registration only"]
    assert 2e-3 < held_out < registration_only  # the calibration predicts another session better than the registration alone, by little
    assert held_out > document["residuals"]["training"]["after"]["rms"]  # and worse than on its own samples
    section = first_section(page)
    assert "RMS per sample (mm)" in section
    assert f"cross-validation {held_out * 1e3:.4g} {registration_only * 1e3:.4g}" in section
    assert f"    cross-validation: {held_out * 1e3:.4g} mm after calibration, {registration_only * 1e3:.4g} mm before" in printed
    assert f"s = {document['residual_ratio']:.3g}" in section  # 7.5: every sigma is scaled by it


def test_the_compensation_s_expected_residual_when_the_document_has_it():
    document = pkm_document()
    document["compensation"] = {"strategy": "C", "label": "C (back_torsion)", "parameters": [], "residuals": [
        {"strategy": "A", "label": "A", "circles": {}, "validation_rms": 9e-6, "validation_max": 2e-5, "predicted_validation_rms": 8e-6},
        {"strategy": "C", "label": "C (back_torsion)", "circles": {}, "validation_rms": 1.1e-6, "validation_max": 3e-6,
         "predicted_validation_rms": 1.25e-6},
    ]}
    lines = headline_lines(document)
    assert "    compensation (C (back_torsion)): 1.25 µm after compensation: the tool position error expected after compensation" in lines
    assert not any("compensation (A)" in line for line in lines)  # only the strategy the commands were computed with
    assert re.search(r"compensation \(C \(back_torsion\)\) 1\.25 ", first_section(report_html(document)))
    for entry in document["compensation"]["residuals"]:
        del entry["predicted_validation_rms"]
    assert not any("compensation" in line for line in headline_lines(document))  # the key absent: nothing said


def test_held_out_sets_as_one_object_or_a_list():
    document = serial_document()
    one = [f.label for f in headline(document).accuracy]
    assert one == ["training samples", "held-out samples (held_out.csv)", "cross-validation (5-fold)"]
    listed = copy.deepcopy(document)
    second = {**copy.deepcopy(document["residuals"]["validation"]), "source": "day2.csv"}
    listed["residuals"]["validation"] = [document["residuals"]["validation"], second]
    assert [f.label for f in headline(listed).accuracy] == [
        "training samples", "held-out samples (held_out.csv)", "held-out samples (day2.csv)", "cross-validation (5-fold)"]
    # the fit is the full geometry: its own cross-validated RMS, with registration only's beside it
    cv = headline(document).accuracy[-1]
    assert (cv.rms, cv.before) == (4.27e-3, 3.76e-3)


def test_a_document_without_flags_is_flagged_as_it_would_be_written():
    document = serial_document()  # no significant / flags fields: a results.json written before them
    summary = headline(document)
    assert [e["name"] for e in summary.machine.significant] == ["arm_2_joint_offset"]  # 4.4e-3 ± 6e-4 rad, tolerance 1e-2
    assert [g.label for g in summary.registration] == ["instrument", "target"]
    far = {"name": "mocap_instrument_x", "status": "kept", "identified": 6.1e-3, "sigma": 6.4e-4, "tolerance": 1e-3, "source": "mocap"}
    assert parameter_flags(far) == (True, [])  # 6.1 mm ± 0.64 mm against 1 mm: a registration is not judged
    assert parameter_flags({**far, "source": "machine"}) == (True, [BEYOND_TOLERANCE])
    # ES 28 of the noisy paper run: 58 µm ± 38 µm against 20 µm was "beyond tolerance" and "within 2σ of 0"
    spider = {"status": "kept", "identified": 5.785e-5, "sigma": 3.771e-5, "tolerance": 2e-5, "source": "machine"}
    assert parameter_flags(spider) == (False, [NOT_SIGNIFICANT])
    assert parameter_flags({**spider, "status": "correlated"}) == (None, [])
    assert parameter_flags({**spider, "sigma": None}) == (None, [])
