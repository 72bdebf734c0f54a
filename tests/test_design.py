"""kincal design: the subset of candidate set-ups that pins the error sources best within a budget.

Checked against: exhaustive search over every subset (the selection), direct evaluation of the
criteria (the low-rank updates), the Schur complement of the full information (set-ups with
their own instrument ES), :func:`kincal.plan` of the designed experiment against the nine-circle
experiment, and a Monte Carlo of noisy identifications of the designed experiment on the full
nonlinear true machine.
"""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest
import yaml
from conftest import MACHINES
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import chi2

from kincal.commands.cli import main
from kincal.errors import ConfigError, UnknownNameError
from kincal.planning.design import _entry, design, designed_text, load_design, setup_rows
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import identify, setup_model
from kincal.identification.measurement_model import MeasurementModel
from kincal.identification.pipeline import noise_of
from kincal.planning.plan import plan
from kincal.planning.selection import _scores, criterion_value, information_factor, select, stack_factors

NINE = MACHINES / "tsai_pkm" / "nine_circles_experiment.yaml"
TOOL = MACHINES / "machine_tool_3axis" / "interferometer_experiment.yaml"
BUNDLED = MACHINES / "tsai_pkm" / "design_experiment.yaml"  # NINE with design_file's block
PAPER_ES = ("left_ground_axial", "back_ground_axial", "right_bend_x", "back_torsion")
CIRCLES = {  # 324 circles of 150 mm about a grid of table-ball centres, three tool-ball offsets; 74 stay in the workspace
    "centre_grid": {"center": [0, 0, -0.9], "size": [0.1, 0.1, 0.5], "shape": [3, 3, 4]},
    "planes": ["XY", "YZ", "ZX"], "radii": ["150 mm"], "tool_balls": [[0.03, 0, 0], [0, 0.03, 0], [0, 0, 0.03]], "samples": 51,
}


def design_file(folder, base=NINE, name="design.yaml", **block):
    """``base`` (its set-ups are the user's plan) with a design block: at most 9 circles, worst relative to the plan (as BUNDLED's)."""
    document = yaml.safe_load(base.read_text())
    document["design"] = {"budget": {"setups": 9}, "criterion": "worst", "scale": "plan", "error_sources": list(PAPER_ES),
                          "candidates": [{"instrument": "bb", "circles": CIRCLES}], **block}
    path = folder / name
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


# ----------------------------------------------------------------------------------- the selection


def random_factors(rng, count, size):
    return stack_factors([information_factor(rng.standard_normal((rng.integers(1, 4), size)) * rng.uniform(0.1, 3.0, size))
                          for _ in range(count)])


@given(st.integers(0, 2**32 - 1))
def test_low_rank_scores_equal_the_criteria_evaluated_directly(seed):
    rng = np.random.default_rng(seed)
    factors = random_factors(rng, 8, 5)
    base = np.eye(5) + factors[0] @ factors[0].T
    chosen, weights = np.array([1, 3]), rng.uniform(0.5, 2.0, 2)
    for criterion in ("D", "A", "worst"):
        value, tie_break = _scores(base, factors, criterion, chosen, weights)
        direct = [criterion_value(base + f @ f.T, criterion, chosen, weights) for f in factors]
        np.testing.assert_allclose(value, direct, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(tie_break, [criterion_value(base + f @ f.T, "A" if criterion != "D" else "D", chosen, weights)
                                               for f in factors], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("criterion, least_found", [("D", 34), ("A", 34), ("worst", 28)])
def test_greedy_with_exchange_finds_the_best_subset_nearly_always(criterion, least_found):
    """40 random problems (12 candidates, choose 3): the exhaustive optimum found in most, never worse than greedy alone."""
    found, gaps = 0, []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        factors, chosen = random_factors(rng, 12, 6), np.array([0, 2, 3])
        selection = select(factors, criterion, chosen, readings=np.ones(12), max_setups=3)
        assert len(selection.chosen) == 3 and len(set(selection.chosen)) == 3
        assert selection.value <= selection.greedy_value + 1e-12
        best = min(criterion_value(np.eye(6) + sum(factors[c] @ factors[c].T for c in subset), criterion, chosen)
                   for subset in itertools.combinations(range(12), 3))
        gap = selection.value - best if criterion == "D" else selection.value / best - 1.0
        assert gap >= -1e-9
        found += gap < 1e-9
        gaps.append(gap)
    assert found >= least_found
    assert np.mean(gaps) < 0.03


def test_a_budget_in_readings_is_never_exceeded():
    rng = np.random.default_rng(5)
    factors, readings = random_factors(rng, 30, 6), rng.integers(3, 30, 30)
    selection = select(factors, "D", np.arange(6), readings=readings, max_readings=60)
    assert readings[selection.chosen].sum() <= 60
    assert min(readings[c] for c in range(30) if c not in selection.chosen) > 60 - readings[selection.chosen].sum()  # nothing else fits


def one_es_candidates(readings, information):
    """Factors of candidates on one ES (k = 1): ``readings[c]`` equal rows whose information adds up to ``information[c]``."""
    return stack_factors([information_factor(np.full((r, 1), np.sqrt(f / r))) for r, f in zip(readings, information)])


@pytest.mark.parametrize("criterion", ["D", "A"])
def test_the_prior_is_the_identity_over_the_prior_scale_squared(criterion):
    """``p = 2``: the chosen design's value is the closed form of ``A = I / 4 + sum F_c``, and the subset the exhaustive optimum.

    Two ES, four rank-one candidates, two to choose; a prior ``I / p`` would give ``A = I / 2 + ...``
    and another value.
    """
    rows = np.array([[2.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, -1.5]])
    factors = stack_factors([information_factor(row[None, :]) for row in rows])
    selection = select(factors, criterion, np.arange(2), readings=np.ones(4), max_setups=2, prior_scale=2.0)

    def closed_form(subset):
        information = np.eye(2) / 4.0 + sum(np.outer(rows[c], rows[c]) for c in subset)
        return -np.log(np.linalg.det(information)) if criterion == "D" else np.trace(np.linalg.inv(information))

    values = {subset: closed_form(subset) for subset in itertools.combinations(range(4), 2)}
    best = min(values, key=values.get)
    assert sorted(selection.chosen) == list(best)
    assert selection.value == pytest.approx(values[best], rel=1e-9)
    if criterion == "D":  # e.g. rows 0 and 3: det = (1/4 + 4.25)(1/4 + 2.25) - 0.75^2 = 10.6875
        assert closed_form((0, 3)) == pytest.approx(-np.log(10.6875), rel=1e-12)


def test_a_reading_budget_is_spent_on_the_largest_gain_per_reading():
    """One ES, prior 1, a budget of 4 readings: four one-reading candidates (information 3 each) or one of four readings (information 6).

    Per reading the first step gains ``log(1 + 3) / 1 = 1.39`` against ``log(1 + 6) / 4 = 0.49``,
    so greedy takes the four small ones, ``A = 13``, D ``= -log 13``: the best of every subset
    within the budget. Gained in all (``log 7`` against ``log 4``) it would spend the budget on the big one.
    """
    readings, information = np.array([1, 4, 1, 1, 1]), np.array([3.0, 6.0, 3.0, 3.0, 3.0])
    factors = one_es_candidates(readings, information)
    greedy = select(factors, "D", np.arange(1), readings=readings, max_readings=4, passes=0)
    assert greedy.chosen == [0, 2, 3, 4] and greedy.greedy_value == pytest.approx(-np.log(13.0), rel=1e-12)
    within = [subset for n in range(1, 6) for subset in itertools.combinations(range(5), n) if readings[list(subset)].sum() <= 4]
    assert min(-np.log(1.0 + information[list(subset)].sum()) for subset in within) == pytest.approx(greedy.value, rel=1e-12)
    assert select(factors, "D", np.arange(1), readings=readings, max_readings=4).chosen == [0, 2, 3, 4]  # no exchange improves it


# ----------------------------------------------------------------------------------- the paper's machine


@pytest.fixture(scope="module")
def paper_design(tsai, tmp_path_factory):
    """The bundled design (at most nine circles, the worst sigma of ES 3, 7, 22, 33 relative to the nine-circle experiment's)."""
    folder = tmp_path_factory.mktemp("design")
    return design(load_design(BUNDLED), tsai[1]), folder


def test_at_most_nine_circles_pin_the_paper_es_no_worse_than_the_nine_circle_experiment(paper_design, tsai):
    result, _ = paper_design
    assert result.generated == 324 and len(result.candidates) == 74 and len(result.skipped) == 250
    assert len(result.selection.chosen) <= 9
    nine = plan(load_experiment(NINE), tsai[1])
    names = [p.name for p in result.designed.experiment.parameters]
    for name in PAPER_ES:
        designed, reference = result.designed.predicted_sigma[names.index(name)], nine.predicted_sigma[names.index(name)]
        assert designed <= 0.95 * reference, name  # 0.76 to 0.90 of the nine circles'
    assert result.plan_value == pytest.approx(1.0)  # the user's plan against itself
    assert result.selection.value < 0.95 and result.selection.value <= result.selection.greedy_value


def test_a_monte_carlo_of_the_designed_experiment_spreads_as_predicted(paper_design, tsai):
    """20 noisy identifications (datasheet noise, seeds 100-119) of the designed experiment: readings of the full nonlinear true machine.

    Each ES's empirical variance lies within the 99.9 % chi-square bounds of its predicted sigma,
    and the mean error within 4 predicted sigmas / sqrt(20) of the truth. The fit is the paper's
    linear least squares (a third of the nonlinear fit's time; test_plan checks the nonlinear
    fit's sigmas against the plan's).
    """
    result, folder = paper_design
    path = folder / "designed.yaml"
    path.write_text(designed_text(result))
    experiment = load_experiment(path)
    names = [p.name for p in experiment.parameters]
    columns = [names.index(name) for name in PAPER_ES]
    runs, linear = 20, dataclasses.replace(experiment.fit, solver="linear")
    estimates = []
    for seed in range(100, 100 + runs):
        run = identify(dataclasses.replace(experiment, noise="datasheet", seed=seed, fit=linear), kinematics=tsai[1])
        assert run.pruning.kept == result.designed.pruning.kept
        estimates.append(run.values()[columns])
    estimates = np.array(estimates)
    truth = np.array([experiment.true_errors[name] for name in PAPER_ES])
    predicted = result.designed.predicted_sigma[columns]
    spread = estimates.std(axis=0, ddof=1)
    low, high = (np.sqrt(chi2.ppf(q, runs - 1) / (runs - 1)) for q in (0.0005, 0.9995))
    assert np.all((spread / predicted > low) & (spread / predicted < high)), spread / predicted
    assert np.all(np.abs(estimates.mean(axis=0) - truth) < 4 * predicted / np.sqrt(runs))


def test_the_designed_experiment_is_one_kincal_run_accepts(tmp_path, capsys):
    """kincal design --out: the designed file, results.json, report.html; then kincal run on the designed file (4 of 48 circles)."""
    circles = {**CIRCLES, "centre_grid": {"center": [0, 0, -0.9], "size": [0, 0, 0.5], "shape": [1, 1, 4]},
               "tool_balls": [[0, 0, 0], [0.03, 0, 0], [0, 0.03, 0], [0, 0, 0.03]]}
    path = design_file(tmp_path, budget={"setups": 4}, candidates=[{"instrument": "bb", "circles": circles}])
    assert main(["design", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr()
    assert "criterion worst on left_ground_axial, back_ground_axial, right_bend_x, back_torsion" in out.out
    skipped = json.loads((tmp_path / "out" / "results.json").read_text())["design"]["candidates"]["skipped"]
    assert f"{skipped} of the 48 candidate set-ups were skipped" in out.err
    designed = tmp_path / "out" / "design_designed.yaml"
    assert designed.read_text().startswith("# kincal designed experiment\n")
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert document["command"] == "design" and document["design"]["experiment_file"] == "design_designed.yaml"
    candidates = document["design"]["candidates"]
    assert candidates["generated"] == 48 and candidates["usable"] == 34 and candidates["skipped"] == 14
    assert len(document["design"]["chosen"]) == 4
    assert len(candidates["skipped_reasons"]) == min(3, skipped)
    assert document["design"]["criterion_value"]["plan"] == pytest.approx(1.0)
    by_name = {e["name"]: e for e in document["error_sources"]}
    for name in PAPER_ES:  # four circles against the nine of the experiment: each sigma predicted, beside the plan's
        assert by_name[name]["predicted_sigma"] > 0 and by_name[name]["plan_predicted_sigma"] > 0
    assert "Design" in (tmp_path / "out" / "report.html").read_text()
    assert main(["run", str(designed), "--out", str(tmp_path / "run")]) == 0
    run = json.loads((tmp_path / "run" / "results.json").read_text())
    assert run["measurement_count"] == sum(c["readings"] for c in document["design"]["chosen"])
    identified = {e["name"]: e["identified"] for e in run["error_sources"]}
    assert identified["left_ground_axial"] == pytest.approx(50e-6, abs=4 * by_name["left_ground_axial"]["predicted_sigma"])


def test_skipped_candidates_are_those_that_leave_the_workspace(paper_design):
    """Every skipped circle has a tool position outside the workspace box; every usable one stays inside."""
    result, _ = paper_design
    experiment = result.problem.experiment
    workspace = experiment.machine.workspace
    usable = {c.label for c in result.candidates}
    from kincal.planning.design_block import generate

    for candidate in generate(result.problem.spec, experiment, result.designed.kinematics):
        entry = _entry(experiment, candidate)
        inside = workspace.contains(entry.instrument.trajectory(entry.setup)[:, :3, 3]).all()
        assert inside == (candidate.label in usable), candidate.label
    assert all("is outside the workspace" in reason for reason in result.skipped)


# ----------------------------------------------------------------------------------- other machines


def test_own_instrument_es_are_eliminated_by_the_schur_complement(tmp_path):
    """A per-set-up interferometer line: its rows on the machine ES carry the information left once its own ES are fitted."""
    experiment = load_experiment(TOOL)
    from kincal.model.kinematics import Kinematics

    kinematics = Kinematics(experiment.machine)
    entry = experiment.setups[0]  # li/X_mid, errors: per_setup
    base = [*experiment.machine.parameters]
    seen = setup_rows(experiment, kinematics, None, entry, base)
    rows, size = seen.rows, seen.readings
    model_setup = setup_model(experiment, kinematics, entry)
    model = MeasurementModel(kinematics, [model_setup], experiment.parameters)
    nominal, matrix = model.evaluate(np.zeros(len(experiment.parameters)), with_matrix=True)
    weighted = matrix / noise_of(model, nominal)[:, None]
    machine, own = weighted[:, : len(base)], weighted[:, model_setup.errors]
    schur = machine.T @ machine - machine.T @ own @ np.linalg.pinv(own.T @ own) @ own.T @ machine
    np.testing.assert_allclose(rows.T @ rows, schur, atol=1e-9 * np.abs(machine.T @ machine).max())
    assert size == 11


def test_machine_tool_lines_design_recovers_the_injected_errors(tmp_path, capsys):
    """Interferometer lines along each axis (per-set-up ES) and the experiment's tracker clouds as candidates; noise-free run."""
    document = yaml.safe_load(TOOL.read_text())
    document["design"] = {
        "budget": {"setups": 10}, "criterion": "D",
        "candidates": [{"instrument": "li", "lines": {"across": [3, 3], "targets": [[0, 0, 0], [0.1, 0.1, 0]], "samples": 11}},
                       {"instrument": "lt", "setups": document["instruments"][1]["setups"]}],
    }
    path = tmp_path / "tool_design.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    result = design(load_design(path))
    assert result.generated == 56 and not result.skipped  # 3 axes x 9 lines x 2 reflectors, and 2 clouds
    assert len(result.selection.chosen) == 10
    assert result.selection.value < result.plan_value  # beats the experiment's own 11 set-ups on D
    designed = tmp_path / "designed.yaml"
    designed.write_text(designed_text(result))
    run = identify(load_experiment(designed))
    names = [p.name for p in run.experiment.parameters]
    for name, value in run.experiment.true_errors.items():
        assert run.values()[names.index(name)] == pytest.approx(value, rel=1e-6)


def test_serial_arm_tracker_points_from_joint_space(tmp_path, arm6r):
    """A tracker on a bare 6R URDF: 30 of 120 random postures; the design's D beats the first 30 postures' (and the IK misses are skipped)."""
    document = {
        "kincal_experiment": 1, "machine": str(MACHINES / "arm6r" / "arm6r.urdf"), "eij": {"method": "exact"},
        "instruments": [{"label": "lt", "type": "laser_tracker", "errors": "shared", "setups": [
            {"label": "home", "tracker_position": [2.0, 0.5, 0.3], "points": [[0.3, 0.2, 0.5, 0, 0, 0]]}]}],
        "design": {"budget": {"setups": 30}, "criterion": "D", "candidates": [{"instrument": "lt", "label": "posture_", "points": {
            "tracker_position": [2.0, 0.5, 0.3],
            "joint_space": {"count": 120, "seed": 4, "low": [-0.8, -0.9, 0.3, -1.0, 0.3, -1.0], "high": [0.8, 0.1, 1.3, 1.0, 1.3, 1.0]}}}]},
    }
    path = tmp_path / "arm_design.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    result = design(load_design(path), arm6r[1])
    assert result.generated == 120 and len(result.candidates) + len(result.skipped) == 120
    assert all("inverse kinematics" in reason for reason in result.skipped)
    first = np.arange(30)
    from kincal.planning.selection import criterion_value as value_of

    kept = result.pruning.kept
    tolerances = np.array([result.base[j].tolerance for j in kept])
    rows = [setup_rows(result.problem.experiment, arm6r[1], None, _entry(result.problem.experiment, result.candidates[c]), result.base).rows
            for c in first]
    information = np.eye(len(kept)) + sum((r[:, kept] * tolerances).T @ (r[:, kept] * tolerances) for r in rows)
    assert result.selection.value < value_of(information, "D", np.arange(len(kept))) - 1.0  # a factor e in det at least
    (setup,) = result.document["instruments"][0]["setups"]
    assert setup["label"] == "posture" and len(setup["points"]) == 30
    assert len(result.designed.pruning.kept) == len(kept)


# ----------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("change, error, message", [
    ({"budget": {"setups": 75}}, ConfigError, r"design.budget.setups: a budget of 75 set-ups is more than the 74 candidate set-ups \(250 skipped\)"),
    ({"budget": {"readings": 4000}}, ConfigError, r"design.budget.readings: a budget of 4000 readings is more than the 3774 readings"),
    ({"budget": {"readings": 50}}, ConfigError, r"design.budget.readings: a budget of 50 readings is less than the smallest candidate's 51"),
    ({"budget": {}}, ConfigError, r"design.budget: give the budget as 'setups'"),
    ({"candidates": []}, ConfigError, r"design: candidates: expected a non-empty list of candidates|design.candidates: expected a non-empty list"),
    ({"candidates": [{"instrument": "bb", "setups": []}]}, ConfigError, r"design.candidates\[0\].setups: expected a non-empty list"),
    ({"error_sources": ["left_ground_axil"]}, UnknownNameError, r"design.error_sources\[0\]: unknown error source 'left_ground_axil'"),
    ({"error_sources": ["right_ground_z"]}, ConfigError, r"design.error_sources\[0\]: no design of these candidates identifies 'right_ground_z' \(correlated"),
    ({"criterion": "E"}, ConfigError, r"design.criterion: expected one of D, A, worst, got 'E'"),
    ({"candidates": [{"instrument": "laser", "circles": CIRCLES}]}, UnknownNameError, r"unknown instrument entry 'laser'; available: bb"),
    ({"candidates": [{"instrument": "bb", "lines": {}}]}, ConfigError, r"'lines' generates laser_interferometer set-ups; instrument entry 'bb' is a ballbar"),
    ({"candidates": [{"instrument": "bb", "circles": {**CIRCLES, "centre_grid": {"center": [0, 0, 0], "size": [0, 0, 0], "shape": [1, 1, 1]}}}]},
     ConfigError, r"design.candidates: every one of the 9 candidate set-ups was skipped; first: set-up 'bb/circle1_1'"),
])
def test_bad_designs(tmp_path, tsai, change, error, message):
    with pytest.raises(error, match=message):
        design(load_design(design_file(tmp_path, **change)), tsai[1])


def test_a_file_without_design_block_and_cli_errors(tmp_path, capsys):
    assert main(["design", str(NINE)]) == 2
    assert "nine_circles_experiment.yaml: the experiment has no 'design' block" in capsys.readouterr().err
    document = yaml.safe_load(TOOL.read_text())
    document["design"] = {"budget": {"setups": 2}, "candidates": [{"instrument": "li", "points": {"tracker_position": [0, 0, 0]}}]}
    path = tmp_path / "wrong.yaml"
    path.write_text(yaml.safe_dump(document))
    assert main(["design", str(path)]) == 2
    assert "'points' generates laser_tracker set-ups; instrument entry 'li' is a laser_interferometer" in capsys.readouterr().err
    document["design"]["candidates"] = [{"instrument": "lt", "points": {"tracker_position": [0, 0, 0], "grid": {}}}]
    path.write_text(yaml.safe_dump(document))
    assert main(["design", str(path)]) == 2
    assert "instrument entry 'lt' must have 'errors: shared'" in capsys.readouterr().err


def test_the_planning_guide_example_runs(monkeypatch):
    import re

    from conftest import REPO

    monkeypatch.chdir(REPO)
    (block,) = re.findall(r"```python\n(.*?)```", (REPO / "docs" / "planning.md").read_text(), flags=re.S)
    namespace: dict = {}
    exec(compile(block, "docs/planning.md", "exec"), namespace)  # noqa: S102 - our own documentation
    assert namespace["sigma_um"] == pytest.approx(51.5, rel=0.01)
    assert namespace["not_pinned"][0] == "back_ground_spider" and "left_ground_axial" in namespace["not_pinned"]
    assert 0 < len(namespace["chosen"]) <= 9 and namespace["ratio"] < 0.95
    assert namespace["text"].startswith("# kincal designed experiment\n")


def test_the_bundled_design_is_the_one_tested(tmp_path):
    assert yaml.safe_load(BUNDLED.read_text())["design"] == yaml.safe_load(design_file(tmp_path).read_text())["design"]
