"""The identification pipeline: the paper's test case, noise-free recovery, pruning, honest sigmas, bad input."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest
import yaml
from conftest import MACHINES
from hypothesis import given, settings
from hypothesis import strategies as st

from kincal import IdentifiabilityError, OutsideWorkspaceError, SolverError, UnitError, UnknownNameError
from kincal.errors import ConfigError, MeasurementFileError
from kincal.identification.experiment import load_experiment
from kincal.identification.least_squares import solve_linear
from kincal.identification.pipeline import identify
from kincal.identification.pruning import prune
from kincal.report.results import results_document, write_results

PAPER = MACHINES / "tsai_pkm" / "paper_experiment.yaml"
INJECTED = {"left_ground_axial": 50e-6, "back_ground_axial": 60e-6, "right_bend_x": np.radians(0.01), "back_torsion": np.radians(0.05)}


@pytest.fixture(scope="module")
def paper():
    return identify(load_experiment(PAPER))


@pytest.fixture(scope="module")
def paper_exact(paper):
    return identify(dataclasses.replace(paper.experiment, eij_method="exact"), kinematics=paper.kinematics)


def write_experiment(tmp_path, change):
    """A copy of the paper experiment with ``change(document)`` applied."""
    document = yaml.safe_load(PAPER.read_text())
    document["machine"] = str(MACHINES / "tsai_pkm" / "tsai_pkm.yaml")
    change(document)
    path = tmp_path / "experiment.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


def check_paper_acceptance(result):
    names = [p.name for p in result.experiment.parameters]
    identified = result.values()
    for name, true in INJECTED.items():
        assert identified[names.index(name)] == pytest.approx(true, rel=5e-3), name
    for j in result.pruning.kept:
        if names[j] not in INJECTED:
            scale = 1e6 if result.experiment.parameters[j].kind == "length" else np.degrees(1.0)
            assert abs(identified[j]) * scale < 2e-3, names[j]


def test_paper_case_with_grid_interpolated_eij(paper):
    assert paper.observed.size == 153
    assert len(paper.experiment.parameters) == 43
    assert paper.grid_nodes == 252
    assert paper.interpolation_error.max_relative < 5e-3
    check_paper_acceptance(paper)
    # the paper's own method, linear least squares on the interpolated EIJ, is close too
    names = [p.name for p in paper.experiment.parameters]
    linear = paper.values(paper.linear)
    for name, true in INJECTED.items():
        assert linear[names.index(name)] == pytest.approx(true, rel=2e-2), name


def test_paper_case_with_exact_eij(paper_exact):
    check_paper_acceptance(paper_exact)
    assert paper_exact.interpolation_error is None


def test_paper_case_with_datasheet_noise_reports_honest_spread(paper):
    noisy = identify(dataclasses.replace(paper.experiment, noise="datasheet", seed=3), kinematics=paper.kinematics)
    assert noisy.final.residual_rms == pytest.approx(0.5e-6, rel=0.3)  # the ball bar's 0.5 µm sigma
    assert noisy.final.residual_variance == pytest.approx(1.0, rel=0.35)
    names = [p.name for p in noisy.experiment.parameters]
    kept = [names[j] for j in noisy.pruning.kept]
    torsion = kept.index("back_torsion")
    assert abs(noisy.final.values[torsion] - INJECTED["back_torsion"]) < 4 * noisy.final.sigma[torsion]


def test_linear_estimate_error_is_second_order(paper_exact):
    experiment = paper_exact.experiment

    def linear_error(scale):
        scaled = dataclasses.replace(experiment, true_errors={k: v * scale for k, v in experiment.true_errors.items()})
        result = identify(dataclasses.replace(scaled, fit=dataclasses.replace(scaled.fit, solver="linear")), kinematics=paper_exact.kinematics)
        return np.abs(result.values(result.linear) - result.true_values).max()

    big, small = linear_error(1.0), linear_error(0.5)
    assert 3.0 < big / small < 5.0


@settings(max_examples=6, deadline=None)
@given(st.data())
def test_noise_free_recovery_of_random_identifiable_errors(paper_exact, data):
    kept = paper_exact.pruning.kept
    parameters = paper_exact.experiment.parameters
    chosen = data.draw(st.lists(st.sampled_from(kept), min_size=1, max_size=6, unique=True))
    signs = data.draw(st.lists(st.floats(-1.0, 1.0).filter(lambda v: abs(v) > 0.1), min_size=len(chosen), max_size=len(chosen)))
    truth = {parameters[j].name: s * parameters[j].tolerance for j, s in zip(chosen, signs)}
    experiment = dataclasses.replace(paper_exact.experiment, true_errors=truth, fit=dataclasses.replace(paper_exact.experiment.fit, preferred=()))
    result = identify(experiment, kinematics=paper_exact.kinematics)
    assert result.pruning.kept == kept  # pruning depends on the set-ups, not on the truth
    tolerances = np.array([p.tolerance for p in parameters])
    assert np.abs(result.values() - result.true_values).max() < 1e-6 * np.abs(result.true_values).max() + 1e-9 * tolerances.max()


def test_pruned_columns_never_change_the_fit_beyond_the_threshold(paper):
    m = paper.matrix
    kept = paper.pruning.kept
    largest = np.abs(m).max()
    tolerance = paper.experiment.fit.correlation_tolerance
    for step in paper.pruning.steps:
        column = m[:, step.parameter]
        if step.status == "unobservable":
            assert np.abs(column).max() < paper.experiment.fit.observability_ratio * largest
        else:
            fit, *_ = np.linalg.lstsq(m[:, kept], column, rcond=None)
            assert np.linalg.norm(column - m[:, kept] @ fit) < 1.01 * tolerance * np.linalg.norm(column)
    assert np.linalg.matrix_rank(m[:, kept]) == len(kept)
    assert paper.pruning.condition_number < 1.0 / tolerance**2


def test_standard_deviations_match_monte_carlo_spread(paper_exact):
    """300 noisy runs: the spread of each estimate matches the sigma reported by each run within 20 %."""
    m, sigma = paper_exact.matrix[:, paper_exact.pruning.kept], paper_exact.sigma
    clean = paper_exact.observed - paper_exact.nominal
    rng = np.random.default_rng(11)
    runs = [solve_linear(m, clean + sigma * rng.standard_normal(sigma.shape), sigma) for _ in range(300)]
    spread = np.std([r.values for r in runs], axis=0, ddof=1)
    reported = np.mean([r.sigma for r in runs], axis=0)
    np.testing.assert_allclose(spread, reported, rtol=0.2)


def test_nonlinear_and_linear_sigmas_agree_on_noisy_data(paper):
    noisy = identify(dataclasses.replace(paper.experiment, noise="datasheet", seed=5, eij_method="exact"), kinematics=paper.kinematics)
    np.testing.assert_allclose(noisy.final.sigma, noisy.linear.sigma, rtol=0.05)


def without_write_time(document: dict) -> dict:
    """``document`` less ``provenance.written``: two documents of one result written a second apart differ only there."""
    return {**document, "provenance": {key: value for key, value in document["provenance"].items() if key != "written"}}


def test_results_document_follows_the_schema(paper, tmp_path):
    from datetime import datetime, timedelta

    write_results(tmp_path / "results.json", paper)
    document = json.loads((tmp_path / "results.json").read_text())
    again = json.loads(json.dumps(results_document(paper, "run")))
    assert without_write_time(document) == without_write_time(again)  # the file is the document (its write time aside)
    for written in (document, again):  # each stamped in UTC to the second
        assert datetime.fromisoformat(written["provenance"]["written"]).utcoffset() == timedelta(0)
    assert document["schema"] == "kincal-results" and document["schema_version"] == 3 and document["command"] == "run"
    assert document["measurement_count"] == 153 and document["sample_count"] == 153
    assert [s["label"] for s in document["setups"]] == ["bb/A", "bb/B", "bb/C"] and sum(s["samples"] for s in document["setups"]) == 153
    assert len(document["samples"]) == 153 and not any(s["rejected"] for s in document["samples"])
    training = document["residuals"]["training"]
    assert training["after"]["rms"] < 1e-9 < training["before"]["rms"]  # noise-free: the calibrated model fits, the nominal does not
    by_name = {entry["name"]: entry for entry in document["error_sources"]}
    assert len(by_name) == 43
    torsion = by_name["back_torsion"]
    assert torsion["index"] == 33 and torsion["unit"] == "rad" and torsion["status"] == "kept"
    assert torsion["identified"] == pytest.approx(np.radians(0.05), rel=1e-6) and torsion["true"] == pytest.approx(np.radians(0.05))
    assert by_name["bb_length"]["source"] == "bb" and by_name["bb_length"]["index"] == 37
    assert by_name["left_bend_y"]["status"] == "unobservable" and by_name["left_bend_y"]["identified"] is None
    merged = [e for e in document["error_sources"] if e["status"] == "correlated"]
    assert merged and all(set(e["merged_into"]) <= set(document["kept"]) for e in merged)
    assert set(document["observability"]) == {"O1", "O2", "O3", "O4", "O5"}
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind


def test_identify_reads_measured_files_and_never_modifies_them(paper, tmp_path):
    from kincal.commands.run import measurement_file, write_outputs

    write_outputs(tmp_path, paper, "run")
    folder = tmp_path / "measurements"
    digests = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}
    measured = dataclasses.replace(paper.experiment, simulated=False, true_errors={})
    result = identify(measured, [measurement_file(folder, entry) for entry in measured.setups], kinematics=paper.kinematics)
    np.testing.assert_allclose(result.values(), paper.values(), atol=1e-12)
    assert digests == {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


# ----------------------------------------------------------------------------- bad input


def test_missing_measurement_file_is_named(paper, tmp_path):
    measured = dataclasses.replace(paper.experiment, simulated=False)
    with pytest.raises(MeasurementFileError, match="bb_A.csv"):
        identify(measured, [tmp_path / "bb_A.csv"] * 3, kinematics=paper.kinematics)


def test_preferred_unobservable_error_source_says_what_would_see_it(tmp_path):
    path = write_experiment(tmp_path, lambda d: d.update(preferred=["left_bend_y"]))
    with pytest.raises(IdentifiabilityError, match=r"preferred error source 'left_bend_y' is not observable.*does not move the tool anywhere"):
        identify(load_experiment(path))

    def only_the_yz_circle(document):  # on the plane x = 0 the left ground joint's axial location does not act
        document.update(preferred=["left_ground_axial"])
        document["instruments"][0]["setups"] = document["instruments"][0]["setups"][1:2]

    path = write_experiment(tmp_path, only_the_yz_circle)
    message = (r"preferred error source 'left_ground_axial' is not observable.*moves the tool by up to 41.1 µm, most at "
               r"\(-0.19, -0.19, -0.52\) m along \(-0.51, -0.36, 0.78\): add a set-up whose readings change along that direction")
    with pytest.raises(IdentifiabilityError, match=message):
        identify(load_experiment(path))


def test_everything_pruned_and_rank_deficiency_are_identifiability_errors():
    from kincal.model.parameters import Parameter

    parameters = [Parameter(f"p{i}", i + 1, "length", 1e-5) for i in range(3)]
    with pytest.raises(IdentifiabilityError, match="M is zero"):
        prune(np.zeros((10, 3)), parameters)
    with pytest.raises(IdentifiabilityError, match="no measurements"):
        prune(np.zeros((0, 3)), parameters)
    column = np.linspace(1, 2, 10)
    with pytest.raises(IdentifiabilityError, match="rank deficient"):
        solve_linear(np.stack([column, 2 * column], axis=1), column, np.ones(10))
    with pytest.raises(IdentifiabilityError, match="cannot identify 2 parameters"):
        solve_linear(np.eye(2), np.ones(2), np.ones(2))


def test_solver_that_does_not_converge_is_a_solver_error(paper):
    with pytest.raises(SolverError, match="did not converge"):
        identify(dataclasses.replace(paper.experiment, fit=dataclasses.replace(paper.experiment.fit, max_iterations=1), true_errors={"back_torsion": 1e-3}), kinematics=paper.kinematics)


def test_setup_leaving_the_workspace_names_the_setup_and_sample(tmp_path):
    def move(document):
        document["instruments"][0]["setups"][0]["table_ball"] = [0.1, 0.0, -0.9]

    with pytest.raises(OutsideWorkspaceError, match=r"set-up 'bb/A': sample \d+: target .* outside the workspace"):
        identify(load_experiment(write_experiment(tmp_path, move)))


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        (lambda d: d.update(colour="red"), ConfigError, r"unknown key 'colour'"),
        (lambda d: d["instruments"][0].update(type="tracker"), UnknownNameError, r"unknown instrument 'tracker' \(did you mean 'laser_tracker'\?\); available: .*ballbar"),
        (lambda d: d["simulation"]["true_errors"].update(nothing=1e-6), UnknownNameError, r"unknown error source 'nothing'"),
        (lambda d: d["simulation"]["true_errors"].update(back_torsion="50 um"), UnitError, r"'um' is not a unit of angle"),
        (lambda d: d.update(preferred=["nope"]), UnknownNameError, r"preferred\[0\]"),
        (lambda d: d["eij"].update(shape=[6, 6]), ConfigError, r"eij.shape"),
        (lambda d: d["eij"].update(interpolation="quadratic"), ConfigError, r"expected one of linear, cubic, spline"),
        (lambda d: d["pruning"].update(observability_ratio=2), ConfigError, r"between 0 and 1"),
        (lambda d: d["solver"].update(method="magic"), ConfigError, r"expected one of linear, nonlinear"),
        (lambda d: d.pop("simulation"), ConfigError, r"no 'measurements' file"),
        (lambda d: d.update(instruments=[]), ConfigError, r"non-empty list of instruments"),
    ],
)
def test_bad_experiment_files_name_the_key(tmp_path, change, error, message):
    with pytest.raises(error, match=message):
        load_experiment(write_experiment(tmp_path, change))


def test_run_refuses_a_foreign_results_file_and_writes_nothing(tmp_path, capsys):
    from kincal.commands.cli import main

    (tmp_path / "results.json").write_text('{"mine": true}\n')
    assert main(["run", str(PAPER), "--out", str(tmp_path)]) == 2
    assert "refusing to replace a folder that is not empty and was not written by kincal" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]
    assert (tmp_path / "results.json").read_text() == '{"mine": true}\n'


def test_nine_circles_beat_the_papers_three_under_noise(paper):
    """Better set-ups, same noise: the standard deviations of the paper's four ES shrink at least 4-fold."""
    noisy_paper = identify(dataclasses.replace(paper.experiment, noise="datasheet", eij_method="exact"), kinematics=paper.kinematics)
    nine = identify(load_experiment(MACHINES / "tsai_pkm" / "nine_circles_experiment.yaml"), kinematics=paper.kinematics)
    assert nine.observed.size == 459
    for name, true in INJECTED.items():
        sigma_paper = dict(zip((noisy_paper.experiment.parameters[j].name for j in noisy_paper.pruning.kept), noisy_paper.final.sigma))[name]
        kept = [nine.experiment.parameters[j].name for j in nine.pruning.kept]
        sigma_nine = nine.final.sigma[kept.index(name)]
        assert sigma_nine < sigma_paper / 4, name
        assert abs(nine.final.values[kept.index(name)] - true) < 4 * sigma_nine, name


@pytest.mark.parametrize("noise", ["-1", "abc", "nan"])
def test_run_rejects_an_impossible_noise_override(capsys, noise):
    from kincal.commands.cli import main

    assert main(["run", str(PAPER), "--noise", noise]) == 2
    assert "--noise takes none, datasheet or a factor >= 0 of the datasheet noise" in capsys.readouterr().err
