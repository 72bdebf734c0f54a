"""What the NC is given from a noisy identification: the posterior mean (shrinkage), the predicted residual, the refusal."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from kincal.compensation.expected_residual import expected_residual, validation_eij
from kincal.compensation.residual_error import compare_strategies, validation_targets
from kincal.compensation.shrinkage import relevance_posterior, relevance_prior, shrink
from kincal.compensation.strategies import compensate, nc_indices
from kincal.identification.experiment import load_experiment
from kincal.identification.pipeline import identify

PAPER = Path(__file__).resolve().parent.parent / "machines" / "tsai_pkm" / "paper_experiment.yaml"


def log_likelihood(v: np.ndarray, c: np.ndarray, tau2: np.ndarray) -> float:
    """``log N(v; 0, C + diag(τ²))`` up to a constant."""
    s = c + np.diag(tau2)
    return float(-0.5 * (np.linalg.slogdet(s)[1] + v @ np.linalg.solve(s, v)))


@pytest.fixture(scope="module")
def paper():
    return identify(load_experiment(PAPER))


@pytest.fixture(scope="module")
def noisy():
    """The paper's three circles with the ball bar's datasheet noise, seed 6 (the seed whose first ascent leaves out ES 3)."""
    return identify(dataclasses.replace(load_experiment(PAPER), noise="datasheet", seed=6))


# ----------------------------------------------------------------------------------- the rule


def test_uncorrelated_estimates_get_the_positive_part_shrinkage():
    rng = np.random.default_rng(4)
    sigma = rng.uniform(0.5, 2.0, 12)
    v = rng.normal(0.0, 1.0, 12) * rng.uniform(0.2, 4.0, 12) * sigma
    tau2, _ = relevance_prior(v, np.diag(sigma**2))
    mean, covariance = relevance_posterior(v, np.diag(sigma**2), tau2)
    assert np.allclose(tau2, np.maximum(0.0, v**2 - sigma**2), rtol=1e-12, atol=1e-14)
    assert np.allclose(mean, v * np.maximum(0.0, 1.0 - sigma**2 / v**2), rtol=1e-12, atol=1e-14)
    assert 0 < np.count_nonzero(mean == 0.0) < 12  # some left out, some kept
    kept = tau2 > 0
    assert np.allclose(np.diag(covariance)[kept], tau2[kept] * sigma[kept] ** 2 / (tau2[kept] + sigma[kept] ** 2), rtol=1e-12)


def test_correlated_prior_is_a_likelihood_maximum_and_the_posterior_is_bayes():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(30, 8))
    c = np.linalg.inv(a.T @ a) * 4.0
    v = rng.multivariate_normal(np.array([3.0, 0, 0, -2.0, 0, 1.0, 0, 0]), c)
    tau2, _ = relevance_prior(v, c)
    best = log_likelihood(v, c, tau2)
    sigma2 = np.diag(c)
    assert best >= log_likelihood(v, c, np.maximum(0.0, v**2 - sigma2)) - 1e-12  # at least the per-parameter rule's
    for j in range(8):  # a maximum in every coordinate
        for step in (0.5, 2.0):
            other = tau2.copy()
            other[j] = tau2[j] * step if tau2[j] > 0 else 0.1 * sigma2[j]
            assert log_likelihood(v, c, other) <= best + 1e-9
    mean, covariance = relevance_posterior(v, c, tau2)
    t = np.diag(tau2)
    gain = t @ np.linalg.inv(c + t)
    assert np.allclose(mean, gain @ v, rtol=1e-9, atol=1e-12)
    assert np.allclose(covariance, t - gain @ t, rtol=1e-7, atol=1e-10 * np.abs(covariance).max())


def test_a_combination_the_data_fix_survives_where_the_per_parameter_rule_loses_it():
    # two ES of sigma 10 with correlation -0.99: their sum is known to ±1.4, their difference to ±20
    c = 100.0 * np.array([[1.0, -0.99], [-0.99, 1.0]])
    v = np.array([12.0, -2.0])
    tau2, _ = relevance_prior(v, c)
    mean, _ = relevance_posterior(v, c, tau2)
    assert mean.sum() == pytest.approx(9.82, abs=0.01)  # the sum, 10, shrunk by 2 %
    per_parameter = v * np.maximum(0.0, 1.0 - np.diag(c) / v**2)
    assert per_parameter.sum() == pytest.approx(3.67, abs=0.01)  # shrunk alone, the sum loses 6.3 of its sigmas


def test_noise_free_values_are_written_as_identified(paper):
    posterior = shrink(paper)
    raw = paper.final.values
    assert posterior.rule == "relevance"
    big = np.abs(raw) > 1e-9
    assert np.count_nonzero(big) == 4 and np.allclose(posterior.mean[big], raw[big], rtol=1e-9, atol=0.0)
    assert np.abs(posterior.mean - raw).max() < 1e-12
    assert all(e.reason.startswith("kept: determined") for e in posterior.entries if abs(e.raw) > 1e-9)


def test_tolerance_prior_values_are_not_shrunk_twice(noisy):
    experiment = noisy.experiment
    identification = identify(dataclasses.replace(experiment, fit=dataclasses.replace(experiment.fit, prior="tolerance")))
    posterior = shrink(identification)
    assert posterior.rule == "tolerance prior"
    assert np.array_equal(posterior.mean, identification.final.values)
    assert np.array_equal(posterior.posterior_covariance, identification.final.covariance)
    nc = nc_indices(experiment.machine)
    assert np.array_equal(compensate(identification, "A").nc_values[nc], identification.values()[nc])
    assert all(e.reason.startswith("already a posterior mean (prior: tolerance)") for e in posterior.entries)


# ----------------------------------------------------------------------------------- the paper's case with noise


def test_with_noise_no_strategy_is_worse_than_none_and_the_prediction_holds(noisy):
    results = {r.compensation.strategy: r for r in compare_strategies(noisy)}
    none = results["none"].validation_rms
    assert none == pytest.approx(89.56e-6, rel=1e-3)
    for strategy, result in results.items():
        assert result.validation_rms <= none * 1.0001, strategy
        assert result.predicted.rms == pytest.approx(result.validation_rms, rel=0.1), strategy
        assert 0.0 < result.predicted.sigma < 0.1 * result.predicted.rms
    assert results["C"].validation_rms < 3e-6  # raw least squares: 39.7 µm
    assert results["C"].circles["bb/C"].peak_to_valley < results["none"].circles["bb/C"].peak_to_valley  # raw: 55 µm against 5.6
    entries = {e.name: e for e in results["A"].compensation.shrinkage.entries}
    assert entries["left_ground_y"].written == 0.0 and entries["left_ground_y"].reason.startswith("left out: not told from 0")
    assert entries["back_torsion"].written == pytest.approx(np.radians(0.05), rel=0.02)  # true 0.05°, raw 0.057°
    raw_c = compare_strategies(noisy, strategies=["C"], shrink=False)[0]
    assert raw_c.validation_rms > 35e-6  # what the raw values do: 39.7 µm
    assert raw_c.predicted.rms == pytest.approx(raw_c.validation_rms, rel=0.1)


def test_the_predicted_rms_is_the_posterior_expectation(noisy):
    """The closed form against draws of e ~ N(m, P) through the same linear map."""
    posterior = shrink(noisy)
    eij = validation_eij(noisy.kinematics, validation_targets(noisy.kinematics, 50, seed=3))
    compensation = compensate(noisy, "A", shrink=False)  # a written vector away from the mean
    predicted = expected_residual(posterior, compensation, eij)
    n_e = eij.shape[2]
    machine = [k for k, j in enumerate(posterior.kept) if j < n_e]
    columns = [posterior.kept[k] for k in machine]
    draws = np.random.default_rng(0).multivariate_normal(posterior.mean[machine], posterior.posterior_covariance[np.ix_(machine, machine)],
                                                         20000, method="eigh")
    full = np.zeros((len(draws), n_e))
    full[:, columns] = draws
    r = np.einsum("nrj,dj->dnr", eij, full - (compensation.nc_values + compensation.extra_values))
    rms = np.sqrt(np.mean(np.sum(r**2, axis=2), axis=1))
    assert predicted.rms == pytest.approx(np.sqrt(np.mean(rms**2)), rel=2e-3)
    assert predicted.sigma == pytest.approx(np.std(rms), rel=0.05)
    assert predicted.rms**2 == pytest.approx(predicted.systematic**2 + predicted.spread**2, rel=1e-12)
    assert predicted.systematic > 3 * predicted.spread > 0.0  # the raw values are far from the posterior mean


# ----------------------------------------------------------------------------------- Monte Carlo


def test_monte_carlo_the_shrunk_compensation_beats_raw_least_squares_and_never_loses_to_none_beyond_the_noise(paper):
    """The linearised paper's case, 2 x 250 runs: readings y = M e + noise, the linear fit, A and C written raw and shrunk.

    Truths: the paper's four errors, and every kept ES drawn uniformly within its tolerance. The
    residual is the linear one on 200 validation poses, ``|G (e - ẽ)|``; "the noise" is what the raw
    values' noise alone adds, ``sqrt(tr(G_w C_ww G_wᵀ))``.
    """
    experiment = paper.experiment
    matrix, sigma, kept = paper.matrix, paper.sigma, np.array(paper.pruning.kept)
    n_e = paper.kinematics.n_e
    eij = validation_eij(paper.kinematics, validation_targets(paper.kinematics))
    q = np.einsum("nri,nrj->ij", eij, eij) / len(eij)  # the validation metric: RMS² = eᵀ Q e
    tolerance = np.array([p.tolerance for p in experiment.parameters])
    nc = set(nc_indices(experiment.machine).tolist())
    written_sets = {"A": nc, "C": nc | {experiment.machine.parameter_index("back_torsion")}}
    jacobian = matrix[:, kept] / sigma[:, None]
    solve, inverse = np.linalg.pinv(jacobian), np.linalg.inv(jacobian.T @ jacobian)
    rng = np.random.default_rng(11)

    def rms(e: np.ndarray) -> float:
        return float(np.sqrt(e @ q @ e))

    for truth in ("paper", "dense"):
        runs: dict[str, list[float]] = {key: [] for key in ("none", "raw A", "raw C", "A", "C", "noise A", "noise C")}
        for _ in range(250):
            e = np.zeros(len(experiment.parameters))
            if truth == "paper":
                e[:n_e] = paper.true_values[:n_e]
            else:
                e[kept] = rng.uniform(-1.0, 1.0, len(kept)) * tolerance[kept]
            y = matrix @ e / sigma + rng.normal(size=len(sigma))
            x = solve @ y
            c = np.sum((y - jacobian @ x) ** 2) / (len(y) - len(kept)) * inverse
            tau2, _ = relevance_prior(x, c)
            m, _ = relevance_posterior(x, c, tau2)
            runs["none"].append(rms(e[:n_e]))
            for name, columns in written_sets.items():
                select = np.array([j in columns for j in kept])
                for label, values in ((f"raw {name}", x), (name, m)):
                    w = np.zeros(n_e)
                    w[kept[select]] = values[select]
                    runs[label].append(rms(e[:n_e] - w))
                g = np.zeros((n_e, select.sum()))
                g[kept[select], np.arange(select.sum())] = 1.0
                runs[f"noise {name}"].append(float(np.sqrt(np.trace(g.T @ q @ g @ c[np.ix_(select, select)]))))
        r = {key: np.array(value) for key, value in runs.items()}
        for name in ("A", "C"):
            gain = r[f"raw {name}"] - r[name]
            assert gain.mean() > 3.0 * gain.std() / np.sqrt(len(gain)) > 0.0, (truth, name)  # better than raw on average
            assert r[name].mean() < r["none"].mean(), (truth, name)
            excess = (r[name] - r["none"]) / r[f"noise {name}"]
            assert excess.max() < 1.6, (truth, name)  # never worse than none beyond the noise
            if truth == "paper":
                assert excess.max() < 0.5, name
        assert ((r["raw A"] - r["none"]) / r["noise A"]).max() > 1.6  # the raw values do lose beyond it
        if truth == "paper":
            assert r["C"].mean() < 0.1 * r["raw C"].mean() and r["C"].max() < r["none"].min()


# ----------------------------------------------------------------------------------- the command


def test_a_strategy_predicted_worse_than_none_is_not_written_without_force(tmp_path, capsys):
    from kincal.commands.cli import main

    experiment = tmp_path / "noisy.yaml"
    experiment.write_text(PAPER.read_text(encoding="utf-8").replace("  noise: none", "  noise: datasheet"), encoding="utf-8")
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n0.1,0.05,-1.0\n", encoding="utf-8")
    out, nc = tmp_path / "commands.csv", tmp_path / "nc.yaml"
    argv = ["compensate", str(experiment), "--trajectory", str(trajectory), "--out", str(out), "--nc-parameters", str(nc), "--strategy", "A"]
    # seed 1, raw least squares: A's validation RMS 119 µm on the true machine, 89.6 without compensation
    assert main([*argv, "--no-shrink"]) == 2
    error = capsys.readouterr().err
    assert error.startswith("kincal: error: strategy A is predicted worse than no compensation on the validation poses (119 ± 0.11 µm RMS "
                            "against 89.6 µm for none); nothing written; --force writes it anyway")
    assert error.count("\n") == 1 and not out.exists() and not nc.exists()
    assert main([*argv, "--no-shrink", "--force"]) == 0
    assert "WORSE than none, written with --force" in capsys.readouterr().out and out.exists()
    # the posterior mean: predicted (and, on the true machine, found) better than none; every nc value the fit estimated says why
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "predicted validation rms 87.7 ± 0.11 µm (none: 89.6 µm)" in printed and "WORSE" not in printed
    assert "left out: not told from 0 (|v| = 0.903 σ)" in printed and "shrunk by 24.9 % (|v| = 1.46 σ)" in printed
    text = nc.read_text()
    assert "  - {name: left_ground_y, index: 1, unit: m, value: 0.0}\n    # identified -2.8824e-05 ± 3.19e-05 m: left out: not told from 0" in text


def test_the_results_file_records_the_shrinkage_and_the_predictions(tmp_path):
    import json
    import re

    from kincal.commands.cli import main

    experiment = tmp_path / "noisy.yaml"
    experiment.write_text(PAPER.read_text(encoding="utf-8").replace("  noise: none", "  noise: datasheet"), encoding="utf-8")
    trajectory = tmp_path / "poses.csv"
    trajectory.write_text("x,y,z\n0,0,-0.9\n", encoding="utf-8")
    assert main(["compensate", str(experiment), "--trajectory", str(trajectory), "--out", str(tmp_path / "c.csv"), "--report", str(tmp_path / "r")]) == 0
    section = json.loads((tmp_path / "r" / "results.json").read_text())["compensation"]
    shrinkage = section["shrinkage"]
    assert shrinkage["rule"] == "relevance" and shrinkage["sweeps"] > 0
    assert shrinkage["left_out"] == ["left_ground_y", "right_ground_y", "back_ground_y", "left_actuator", "right_actuator", "back_actuator"]
    entry = {e["name"]: e for e in shrinkage["parameters"]}["left_ground_axial"]
    assert entry["raw"] == pytest.approx(67.99e-6, rel=1e-3) and entry["sigma"] == pytest.approx(46.5e-6, rel=1e-2)
    assert entry["written"] == pytest.approx(51.05e-6, rel=1e-3) and entry["role"] == "nc" and entry["reason"].startswith("shrunk by 24.9 %")
    assert {e["name"]: e["role"] for e in shrinkage["parameters"]}["back_torsion"] == "extended"
    assert section["predicted_validation_rms"] == pytest.approx(2.04e-6, rel=0.02) and 0 < section["predicted_validation_rms_sigma"] < 2e-7
    for result in section["residuals"]:
        assert result["predicted_validation_rms"] == pytest.approx(result["validation_rms"], rel=0.05), result["strategy"]
        assert result["predicted_validation_rms_sigma"] > 0.0
    schema = (PAPER.parents[2] / "docs" / "results-schema.md").read_text(encoding="utf-8")
    part = schema[schema.index("## `compensation`"): schema.index("## `kincal montecarlo`")]
    documented = set()
    for cell in re.findall(r"^\| ([^|]+?) \|", part, flags=re.M):  # `residuals[].a`, `.b`: .b is residuals[].b
        names = re.findall(r"`([a-z_0-9.\[\]]+)`", cell)
        prefix = names[0].rsplit(".", 1)[0] if names and "." in names[0] else ""
        documented |= {(prefix + name if name.startswith(".") else name).removesuffix("[]") for name in names}
    written = {*section, *(f"shrinkage.{k}" for k in shrinkage), *(f"residuals[].{k}" for k in section["residuals"][0])}
    wanted = {k for k in written if "shrinkage" in k or "predicted" in k}
    assert len(wanted) == 9 and wanted <= documented, sorted(wanted - documented)
