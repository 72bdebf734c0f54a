"""kincal plan: the predicted sigma of every kept ES, before anything is measured.

The truth it is checked against: the standard deviations the whole pipeline reports on readings
of the full nonlinear true machine with the datasheet noise (``kincal run --noise datasheet``),
divided by that run's residual ratio ``s``; the README's figures; the scaling of a covariance
with the noise; and the posterior covariance of the fit's tolerance prior.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from conftest import MACHINES
from test_compensation import arm_experiment

from kincal.commands.cli import main
from kincal.errors import ConfigError, IdentifiabilityError, PoseError
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import identify
from kincal.planning.plan import PINNED_RATIO, plan, predicted_covariance
from kincal.report.plan_results import plan_document

PAPER = MACHINES / "tsai_pkm" / "paper_experiment.yaml"
NINE = MACHINES / "tsai_pkm" / "nine_circles_experiment.yaml"
TOOL = MACHINES / "machine_tool_3axis" / "interferometer_experiment.yaml"
README_SIGMA = {  # README table, kincal run --noise datasheet (seed 1): ES 3, 7 in m, ES 22, 33 in degrees
    PAPER: {"left_ground_axial": 46.5e-6, "back_ground_axial": 54.2e-6, "right_bend_x": 0.0068, "back_torsion": 0.0028},
    NINE: {"left_ground_axial": 2.9e-6, "back_ground_axial": 6.6e-6, "right_bend_x": 0.0006, "back_torsion": 0.00015},
}


def noisy(path, **changes):
    return dataclasses.replace(load_experiment(path), noise="datasheet", **changes)


def shown(value: float, kind: str) -> float:
    return float(np.degrees(value)) if kind == "angle" else value


@pytest.fixture(scope="module")
def planned_and_run(tsai):
    """Plan and a noisy identification (datasheet noise, seed 1) of the paper's and the nine-circle experiments."""
    return {path: (plan(noisy(path), tsai[1]), identify(noisy(path), kinematics=tsai[1])) for path in (PAPER, NINE)}


@pytest.mark.parametrize("path", [PAPER, NINE], ids=["paper", "nine_circles"])
def test_predicted_sigma_is_what_a_noisy_identification_reports(planned_and_run, path):
    """The plan's sigmas equal run's sigmas / s (nonlinear fit, exact M at the estimate) to 1 %, with the same kept set."""
    predicted, result = planned_and_run[path]
    assert result.pruning.kept == predicted.pruning.kept
    ratio = result.final.sigma / result.residual_ratio / predicted.kept_sigma
    assert np.all(np.abs(ratio - 1.0) < 0.01), ratio
    linear = result.linear.sigma / np.sqrt(result.linear.residual_variance) / predicted.kept_sigma  # the same linear algebra
    np.testing.assert_allclose(linear, 1.0, rtol=1e-7)


@pytest.mark.parametrize("path", [PAPER, NINE], ids=["paper", "nine_circles"])
def test_the_readme_figures_are_the_plan_times_the_runs_s(planned_and_run, path):
    """README's sigmas (one seeded run) are the plan's to 2 % once scaled by that run's s (0.90 and 0.92)."""
    predicted, result = planned_and_run[path]
    names = [p.name for p in predicted.experiment.parameters]
    for name, readme in README_SIGMA[path].items():
        j = names.index(name)
        kind = predicted.experiment.parameters[j].kind
        reported = shown(result.final.sigma[predicted.pruning.kept.index(j)], kind)
        assert reported == pytest.approx(readme, rel=0.05, abs=0.5e-7 if kind == "length" else 0.5e-5)  # the table's rounding
        assert shown(predicted.predicted_sigma[j], kind) * result.residual_ratio == pytest.approx(reported, rel=0.02)
    if path == PAPER:  # the plan's own expectation: ES 3 ±51.5 µm, ES 7 ±60.0 µm
        assert predicted.predicted_sigma[names.index("left_ground_axial")] == pytest.approx(51.5e-6, rel=0.01)
        assert predicted.predicted_sigma[names.index("back_ground_axial")] == pytest.approx(60.0e-6, rel=0.01)


def test_the_paper_plan_does_not_pin_the_ground_joints_and_nine_circles_do(planned_and_run):
    paper, nine = planned_and_run[PAPER][0], planned_and_run[NINE][0]
    names = [p.name for p in paper.experiment.parameters]
    for name in ("left_ground_axial", "back_ground_axial"):
        assert names.index(name) in paper.unpinned  # ratio 0.74 and 0.86 of the 70 µm tolerance
        assert nine.ratio[names.index(name)] < 0.11
    assert all(paper.ratio[j] >= PINNED_RATIO for j in paper.unpinned)
    assert paper.ratio[names.index("back_torsion")] < PINNED_RATIO


def test_sigma_scales_with_the_instrument_noise(tmp_path, tsai):
    """Twice the ball bar's noise, twice every predicted sigma (the kept set unchanged)."""
    document = yaml.safe_load(PAPER.read_text())
    document["instruments"][0]["options"] = {"noise": "1 um"}
    path = tmp_path / "loud.yaml"
    path.write_text(yaml.safe_dump(document))
    quiet, loud = plan(load_experiment(PAPER), tsai[1]), plan(load_experiment(path), tsai[1])
    assert loud.pruning.kept == quiet.pruning.kept
    np.testing.assert_allclose(loud.kept_sigma, 2.0 * quiet.kept_sigma, rtol=1e-7)
    np.testing.assert_allclose(loud.sigma, 1e-6)


def test_the_tolerance_prior_gives_the_posterior_covariance():
    """With a prior, ``P (P A P + I)^-1 P`` equals ``(A + P^-2)^-1`` and is below the least-squares covariance."""
    rng = np.random.default_rng(3)
    matrix, sigma, prior = rng.standard_normal((40, 5)), rng.uniform(0.5, 2.0, 40), rng.uniform(0.1, 3.0, 5)
    weighted = matrix / sigma[:, None]
    posterior = predicted_covariance(matrix, sigma, prior)
    np.testing.assert_allclose(posterior, np.linalg.inv(weighted.T @ weighted + np.diag(prior**-2.0)), rtol=1e-7)
    assert np.all(np.diag(posterior) < np.diag(predicted_covariance(matrix, sigma)))


def test_the_prior_scale_multiplies_every_tolerance_in_the_plan(tsai):
    """``prior_scale: 3``: the plan's sigma is the closed form ``sqrt(diag((J^T J + (3 T)^-2)^-1))``, ``J = W M`` of the kept ES.

    The paper's plan leaves 13 of its 19 kept ES unpinned, so the prior weighs: with the scale
    ignored (``p = tol``) some sigma would be half of what it is. The two code paths (the plan's
    ``P (P A P + I)^-1 P`` and the inverse here) agree to 2e-10; the tolerance is 1e-7.
    """
    experiment = load_experiment(PAPER)
    experiment = dataclasses.replace(experiment, fit=dataclasses.replace(experiment.fit, prior="tolerance", prior_scale=3.0))
    predicted = plan(experiment, tsai[1])
    kept = predicted.pruning.kept
    weighted = predicted.matrix[:, kept] / predicted.sigma[:, None]
    information = weighted.T @ weighted

    def closed_form(scale):
        return np.sqrt(np.diag(np.linalg.inv(information + np.diag((scale * predicted.tolerances[kept]) ** -2.0))))

    np.testing.assert_allclose(predicted.kept_sigma, closed_form(3.0), rtol=1e-7)
    assert np.max(closed_form(3.0) / closed_form(1.0)) > 1.5  # the scale shows: the worst ES at 1.64 x its tolerance, 0.82 x with p = tol


def test_a_plan_needs_no_readings_and_follows_the_fit_prior(tmp_path, tsai):
    """No simulation block, no measurement files: the plan runs (run refuses); with the fit's tolerance prior it is the posterior.

    The check against the pipeline: a noisy identification with the prior reports
    ``C = (A / s^2 + P^-2)^-1``; its ``A = s^2 (C^-1 - P^-2)`` gives ``(A + P^-2)^-1``, the plan's, to 1 %.
    """
    document = yaml.safe_load(NINE.read_text())
    document["fit"] = {"prior": "tolerance", "prior_scale": 1}
    simulated = tmp_path / "prior.yaml"
    simulated.write_text(yaml.safe_dump(document))
    del document["simulation"]
    path = tmp_path / "unmeasured.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError, match="has no 'measurements' file and the experiment has no 'simulation' block"):
        load_experiment(path)
    with_prior = plan(load_experiment(path, readings_required=False), tsai[1])
    without = plan(load_experiment(NINE), tsai[1])
    assert with_prior.pruning.kept == without.pruning.kept
    assert np.all(with_prior.kept_sigma < without.kept_sigma)
    result = identify(noisy(simulated), kinematics=tsai[1])
    assert result.pruning.kept == with_prior.pruning.kept
    prior_information = np.diag((with_prior.tolerances[with_prior.pruning.kept]) ** -2.0)
    information = result.final.residual_variance * (np.linalg.inv(result.final.covariance) - prior_information)
    expected = np.sqrt(np.diag(np.linalg.inv(information + prior_information)))
    np.testing.assert_allclose(with_prior.kept_sigma, expected, rtol=0.01)


def test_machine_tool_and_serial_arm(tmp_path, arm6r):
    """Per-set-up instrument ES and error functions (the machine tool), a tracker on a bare 6R URDF: against a noisy run.

    The interferometer's noise grows with its reading, so the run weighs its readings a little
    differently from the plan's nominal ones; two of the machine tool's ES sit on the pruning
    thresholds (1.00e-2 of the largest coefficient, an orthogonal part of 9.3e-4), so the
    thresholds are moved off them (0.012, 1.2e-3) for the two to keep the same set.
    """
    tool = load_experiment(TOOL)
    tool = dataclasses.replace(tool, noise="datasheet", fit=dataclasses.replace(tool.fit, observability_ratio=0.012, correlation_tolerance=1.2e-3))
    arm = load_experiment(arm_experiment(tmp_path, arm6r[1]))
    for experiment, kinematics in ((tool, None), (dataclasses.replace(arm, noise="datasheet"), arm6r[1])):
        predicted = plan(experiment, kinematics)
        result = identify(experiment, kinematics=predicted.kinematics)
        assert result.pruning.kept == predicted.pruning.kept
        np.testing.assert_allclose(result.final.sigma / result.residual_ratio, predicted.kept_sigma, rtol=0.03)


def test_postures_are_planned_about_the_registered_instrument_frame(tmp_path, monkeypatch):
    """kincal calibrate's experiment (a 6R arm's postures seen by a far, turned tracker): the plan registers them as the fit does.

    It keeps the fit's 27 ES and predicts its sigma / s to 3 %; linearised about the nominal
    (identity) instrument frame instead, it would not even keep the same set.
    """
    import kincal.planning.plan as planning
    from test_serial_calibration import ARM, calibrated, load_serial, realistic_errors, simulated

    from kincal.model.kinematics import Kinematics

    machine = load_serial(ARM, "tool0")
    data = simulated((machine, Kinematics(machine)), 40, 3, realistic_errors(machine))
    result = calibrated(tmp_path, machine, data).identification
    predicted = plan(result.experiment, result.kinematics)
    assert predicted.pruning.kept == result.pruning.kept and len(predicted.pruning.kept) == 27
    np.testing.assert_allclose(predicted.kept_sigma, result.final.sigma / result.residual_ratio, rtol=0.03)
    monkeypatch.setattr(planning, "register", lambda models, readings: models)
    assert plan(result.experiment, result.kinematics).pruning.kept != result.pruning.kept


def test_results_document_gives_every_es_a_predicted_sigma(planned_and_run, tmp_path, capsys):
    """results.json: every ES has status and predicted_sigma (SI, null unless kept); report.html shows the plan."""
    assert main(["plan", str(PAPER), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr()
    assert "no readings were measured or simulated" in out.out
    assert "kincal: warning: this plan will not pin 13 of the 19 kept error sources" in out.err
    document = json.loads((tmp_path / "results.json").read_text())
    assert document["command"] == "plan" and document["schema_version"] == 3
    predicted = planned_and_run[PAPER][0]
    by_name = {e["name"]: e for e in document["error_sources"]}
    assert len(by_name) == 43
    for j, p in enumerate(predicted.experiment.parameters):
        entry = by_name[p.name]
        if entry["status"] == "kept":
            assert entry["predicted_sigma"] == pytest.approx(predicted.predicted_sigma[j], rel=1e-12)
            assert entry["predicted_ratio"] == pytest.approx(entry["predicted_sigma"] / p.tolerance)
        else:
            assert entry["predicted_sigma"] is None and entry["reason"]
    assert by_name["left_ground_axial"]["pinned"] is False and by_name["back_torsion"]["pinned"] is True
    assert document["singular_values"]["kept_columns"] == 19
    assert document["condition_number"] == pytest.approx(predicted.condition_number)
    html = (tmp_path / "report.html").read_text()
    assert "Predicted precision" in html and "no readings were measured or simulated" in html.lower()
    assert "Identified parameters" not in html and "No parameter was identified" not in html
    assert plan_document(predicted)["error_sources"] == document["error_sources"]
    assert main(["plan", str(PAPER), "--out", str(tmp_path)]) == 0  # its own files are replaced


def test_bad_plans(tmp_path, capsys):
    document = yaml.safe_load(PAPER.read_text())
    document["instruments"][0]["setups"][0]["table_ball"] = [0.0, 0.0, -1.3]
    path = tmp_path / "outside.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(PoseError, match=r"set-up 'bb/A': sample \d+: target .* is outside the workspace"):
        plan(load_experiment(path))
    assert main(["plan", str(path)]) == 2
    assert capsys.readouterr().err.startswith("kincal: error: ")
    document = yaml.safe_load(NINE.read_text())
    assert main(["plan", str(NINE), "--eij", "grid"]) == 2
    assert "--eij grid needs 'eij.shape'" in capsys.readouterr().err
    document["instruments"][0]["setups"] = document["instruments"][0]["setups"][:1]
    document["instruments"][0]["setups"][0]["samples"] = 5
    path = tmp_path / "few.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(IdentifiabilityError):
        plan(load_experiment(path))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "results.json").write_text("{}\n")
    assert main(["plan", str(PAPER), "--out", str(tmp_path / "out")]) == 2
    assert "refusing to overwrite a file kincal did not write" in capsys.readouterr().err
