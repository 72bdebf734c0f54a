"""Mutation check: does the test suite notice a wrong formula in kincal's numerics?

    python benchmarks/mutation_check.py [--only NAME ...] [--tests TEST ...] [--list]

Each mutation below changes one line of kincal's numerics the way a slip would (a sign, a
threshold off by ten, a weight or a variance factor dropped, a square too many, an index range
one short). They cover the core (EIJ, pruning, weights, covariance), the planning (the plan's
prior, the design's prior and its reading-budget gain, the Monte Carlo spread), the MAP fit's
prior, compensation (strategy A's NC values, strategy C's corrected target), the ISO 230-4
figures of a ball-bar circle and the instruments' measurement equations. For each, the repository is
copied to a temporary folder (the working tree is never touched: other processes may be using
it), the line is changed there, and the tests that guard that formula are run on the copy with
``HYPOTHESIS_PROFILE=ci``. A mutation is **killed** when at least one test fails; the script
prints, per mutation, the tests that failed (or ``SURVIVED``) and the time, and exits 1 if any
survived. The unmutated copy is run first with the same tests: they must all pass, or the
check means nothing. ``--tests`` runs other tests against every mutation (``--tests tests/test_identification.py
tests/test_pipeline.py`` asks whether the end-to-end tests alone would notice).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
COPIED = ("kincal", "instruments", "plugins", "machines", "tests", "docs", "pyproject.toml", "README.md")
PACKAGE_DIRS = {"instruments": "instruments", "plugins": "plugins", "machines": "machines"}  # pyproject's package-dir
REASON = 110
"""Characters of pytest's one-line failure reason printed beside a killing test (it shows why the test failed)."""


@dataclass(frozen=True)
class Mutation:
    """One change of one line: ``old`` (found exactly once in ``path``) becomes ``new``; ``tests`` should fail."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]
    meaning: str


MUTATIONS = (
    Mutation(
        "eij-sign", "kincal/model/kinematics.py",
        "return Sensitivity(eij=d[:, :, n_a:], actuators=d[:, :, :n_a])", "return Sensitivity(eij=-d[:, :, n_a:], actuators=d[:, :, :n_a])",
        ("tests/test_kinematics.py",), "the EIJ with the wrong sign",
    ),
    Mutation(
        "eij-closure-sign", "kincal/model/kinematics.py",
        'd = d - np.einsum("nki,nkj->nij", y, b, optimize=True)', 'd = d + np.einsum("nki,nkj->nij", y, b, optimize=True)',
        ("tests/test_kinematics.py",), "the implicit-function term of a closed-loop EIJ added instead of subtracted",
    ),
    Mutation(
        "pruning-threshold", "kincal/identification/pruning.py",
        "if largest[j] < observability_ratio * overall:", "if largest[j] < observability_ratio / 10 * overall:",
        ("tests/test_reliability.py::test_pruning_drops_exactly_the_columns_below_the_observability_ratio",),
        "step 1 of pruning at a tenth of the asked observability ratio",
    ),
    Mutation(
        "correlation-tolerance", "kincal/identification/pruning.py",
        "if sizes[best] < correlation_tolerance:", "if sizes[best] < correlation_tolerance / 10:",
        ("tests/test_reliability.py::test_pruning_keeps_a_column_exactly_when_its_orthogonal_part_reaches_the_tolerance",),
        "step 2 of pruning at a tenth of the asked correlation tolerance",
    ),
    Mutation(
        "unweighted-linear", "kincal/identification/least_squares.py",
        "values = tall_lstsq(weighted / scale, observed / sigma) / scale",
        "values = tall_lstsq(matrix / scale, observed) / scale",
        ("tests/test_reliability.py::test_the_linear_estimate_weighs_each_reading_by_its_noise",),
        "the linear least squares without the 1/sigma weights",
    ),
    Mutation(
        "unweighted-pruning", "kincal/identification/fit.py",
        "matrix[:, columns] / sigma[:, None]", "matrix[:, columns]",
        ("tests/test_reliability.py::test_pruning_sees_w_m_so_a_precise_instrument_keeps_its_error_source",),
        "pruning of M instead of W M (an instrument's noise no longer weighs)",
    ),
    Mutation(
        "covariance-scale", "kincal/identification/least_squares.py",
        "return residual_variance * inverse / np.outer(scale, scale)", "return inverse / np.outer(scale, scale)",
        ("tests/test_reliability.py::test_the_covariance_is_scaled_by_the_residual_variance",),
        "the covariance without the residual variance s^2",
    ),
    # ------------------------------------------------------------------ planning
    Mutation(
        "plan-prior-scale", "kincal/planning/plan.py",
        "prior = options.prior_scale * np.array([parameters[j].tolerance for j in pruning.kept])",
        "prior = np.array([parameters[j].tolerance for j in pruning.kept])",
        ("tests/test_plan.py::test_the_prior_scale_multiplies_every_tolerance_in_the_plan",),
        "the plan's tolerance prior without its prior_scale",
    ),
    Mutation(
        "design-prior-power", "kincal/planning/selection.py",
        "prior = np.eye(size) / prior_scale**2", "prior = np.eye(size) / prior_scale",
        ("tests/test_design.py::test_the_prior_is_the_identity_over_the_prior_scale_squared",),
        "the design's prior information I / p instead of I / p^2",
    ),
    Mutation(
        "design-gain-per-reading", "kincal/planning/selection.py",
        "gain = np.where(allowed, (current - primary) / per, -np.inf)", "gain = np.where(allowed, (current - primary) * per, -np.inf)",
        ("tests/test_design.py::test_a_reading_budget_is_spent_on_the_largest_gain_per_reading",),
        "the reading-budget greedy step's gain times the readings instead of per reading",
    ),
    Mutation(
        "montecarlo-ddof", "kincal/planning/montecarlo.py",
        "return np.std(self._ok(self.estimates) - self.kept_truths, axis=0, ddof=1)",
        "return np.std(self._ok(self.estimates) - self.kept_truths, axis=0, ddof=0)",
        ("tests/test_montecarlo.py::test_the_statistics_of_three_runs_are_the_sample_statistics_with_ddof_1",),
        "the Monte Carlo's empirical sigma with ddof = 0",
    ),
    # ------------------------------------------------------------------ the MAP fit
    Mutation(
        "map-prior-squared", "kincal/identification/fit.py",
        "tolerance_prior = options.prior_scale * np.array([model.parameters[j].tolerance for j in kept])",
        "tolerance_prior = options.prior_scale**2 * np.array([model.parameters[j].tolerance for j in kept])",
        ("tests/test_fit_defaults.py::test_the_fit_prior_is_prior_scale_times_the_tolerance",),
        "the MAP fit's prior sd prior_scale^2 x tolerance instead of prior_scale x tolerance",
    ),
    Mutation(
        "noise-scale-ignored", "kincal/identification/fit.py",
        "prior = tolerance_prior / scale_of_noise", "prior = tolerance_prior",
        ("tests/test_fit_defaults.py::test_the_fit_prior_is_prior_scale_times_the_tolerance",),
        "the MAP fit weighing the readings by their stated noise, not by the noise their residuals show",
    ),
    # ------------------------------------------------------------------ held-out sets and their sigma
    Mutation(
        "new-session-not-registered", "kincal/identification/validation.py",
        "        registration = fit_registration(model, observed, sigma, after, options)",
        "        registration = fit_registration(model, observed, sigma, after, options) if False else None\n        return evaluate(model, observed, before, after), []",
        ("tests/test_sessions.py::test_a_new_session_is_scored_with_the_instrument_registered_again",),
        "a new session scored with the training's registration of the instrument",
    ),
    Mutation(
        "prediction-sigma-parameters-only", "kincal/identification/validation.py",
        "variance = parameter_variance + (unexplained.residual_ratio * sigma) ** 2",
        "variance = parameter_variance + 0.0 * sigma",
        ("tests/test_sessions.py::test_predicted_sigma_covers_about_68_percent_when_the_noise_is_understated",),
        "the held-out predicted sigma from the parameters' covariance alone, without what the model does not explain",
    ),
    # ------------------------------------------------------------------ compensation
    Mutation(
        "strategy-a-last", "kincal/compensation/strategies.py",
        "nc[index] = values[index]", "nc[index[:-1]] = values[index[:-1]]",
        ("tests/test_compensation.py::test_strategy_a_file_holds_every_nc_parameter_of_the_identification",),
        "strategy A writes every nc parameter but the last",
    ),
    Mutation(
        "strategy-c-sign", "kincal/compensation/strategies.py",
        "target[:, :3, 3] -= correction[:, :3]", "target[:, :3, 3] += correction[:, :3]",
        ("tests/test_compensation.py::test_linear_correction_matches_exact_compensation_to_second_order",),
        "strategy C aims at p + d instead of p - d",
    ),
    # ------------------------------------------------------------------ ISO 230-4
    Mutation(
        "iso-circular-deviation", "kincal/report/iso230_4.py",
        "circular_deviation=float(np.ptp(circle.deviations))", "circular_deviation=float(np.max(np.abs(circle.deviations)))",
        ("tests/test_report_iso230_4.py",), "the circular deviation G as the largest |d_k| instead of max d_k - min d_k",
    ),
    Mutation(
        "iso-path-sign", "kincal/report/iso230_4.py",
        "reach = radius + np.asarray(readings, dtype=float)", "reach = radius - np.asarray(readings, dtype=float)",
        ("tests/test_report_iso230_4.py",), "the path's radius L - m instead of L + m",
    ),
    Mutation(
        "iso-hysteresis-mean", "kincal/report/iso230_4.py",
        "hysteresis=float(np.max(np.abs(radii[ccw] - other)))", "hysteresis=float(np.mean(np.abs(radii[ccw] - other)))",
        ("tests/test_report_iso230_4.py",), "the circular hysteresis H as the mean difference of the two runs instead of the largest",
    ),
    # ------------------------------------------------------------------ instruments
    Mutation(
        "ballbar-length-sign", "instruments/ballbar.py",
        "return ca.norm_2(ball - (ca.DM(setup.table_ball) + e_table)) - (setup.radius + e_length)",
        "return ca.norm_2(ball - (ca.DM(setup.table_ball) + e_table)) - (setup.radius - e_length)",
        ("tests/test_instruments.py::test_measurement_equals_numpy[ballbar]",), "the ball bar's length error subtracted from L",
    ),
    Mutation(
        "ballbar-tool-ball-frame", "instruments/ballbar.py",
        "ball = position + rotation @ (ca.DM(setup.tool_ball) + e_tool)", "ball = position + (ca.DM(setup.tool_ball) + e_tool)",
        ("tests/test_instruments.py::test_measurement_equals_numpy[ballbar]",), "the tool ball's offset not turned with the tool",
    ),
    Mutation(
        "tracker-frame", "instruments/laser_tracker.py",
        "return tracker_rotation.T @ (reflector - tracker_position)", "return tracker_rotation @ (reflector - tracker_position)",
        ("tests/test_instruments.py::test_measurement_equals_numpy[laser_tracker]",), "the tracker's rotation instead of its transpose (the reading in the wrong frame)",
    ),
    Mutation(
        "interferometer-scale", "instruments/laser_interferometer.py",
        "return (1 + scale) * ca.dot(beam, reflector - ca.DM(setup.start)) + zero",
        "return (1 - scale) * ca.dot(beam, reflector - ca.DM(setup.start)) + zero",
        ("tests/test_instruments.py::test_measurement_equals_numpy[laser_interferometer]",), "the interferometer's scale error with the wrong sign",
    ),
)


def copy_repository(target: Path) -> None:
    """The files the tests need, copied to ``target``, with ``kincal/<x>`` links for pyproject's package-dir."""
    for name in COPIED:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, target / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        elif source.exists():
            shutil.copy2(source, target / name)
    for package, folder in PACKAGE_DIRS.items():
        (target / "kincal" / package).symlink_to(target / folder, target_is_directory=True)


def run_tests(root: Path, tests: tuple[str, ...]) -> tuple[int, list[str], float]:
    """Run ``tests`` on the copy at ``root``: (exit status, the failed test ids with pytest's one-line reason, seconds)."""
    environment = {**os.environ, "PYTHONPATH": str(root), "HYPOTHESIS_PROFILE": "ci", "KINCAL_DISABLE_PLUGIN_AUTOLOAD": "1",
                   "KINCAL_CACHE_DIR": str(root / ".cache"), "COLUMNS": "250"}  # COLUMNS: room for the reason in pytest's summary
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-o", "addopts=", "-rf", *tests],
        cwd=root, env=environment, capture_output=True, text=True,
    )
    failed = [f"{test} ({reason[:REASON]})" if reason else test
              for test, reason in re.findall(r"^(?:FAILED|ERROR) (\S+)(?: - (.*))?$", done.stdout, re.M)]
    return done.returncode, failed, time.perf_counter() - start


def check_imports_the_copy(root: Path) -> None:
    """The copy, not the installed working tree, is what the tests import."""
    environment = {**os.environ, "PYTHONPATH": str(root)}
    found = subprocess.run([sys.executable, "-c", "import kincal.identification.pruning as m, kincal.instruments.ballbar as b; print(m.__file__); print(b.__file__)"],
                           cwd=root, env=environment, capture_output=True, text=True, check=True).stdout.split()
    if not all(Path(f).resolve().is_relative_to(root.resolve()) for f in found):
        raise SystemExit(f"the copy is not imported first: {found}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutations")
    parser.add_argument("--tests", nargs="+", metavar="TEST", help="run these tests against every mutation instead of its own")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = parser.parse_args()
    mutations = [m if not args.tests else replace(m, tests=tuple(args.tests)) for m in MUTATIONS if not args.only or m.name in args.only]
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:<24} {m.path}: {m.meaning}")
        return 0
    with tempfile.TemporaryDirectory(prefix="kincal-mutation-") as scratch:
        root = Path(scratch) / "repo"
        root.mkdir()
        copy_repository(root)
        check_imports_the_copy(root)
        all_tests = tuple(dict.fromkeys(t for m in mutations for t in m.tests))
        status, failed, seconds = run_tests(root, all_tests)
        print(f"unmutated: {'all pass' if status == 0 else 'FAILS: ' + ', '.join(failed)} ({seconds:.0f} s, {len(all_tests)} test targets)")
        if status != 0:
            return 2
        survivors = []
        for m in mutations:
            path = root / m.path
            original = path.read_text(encoding="utf-8")
            if original.count(m.old) != 1:
                print(f"{m.name}: the line to mutate is not in {m.path} exactly once; update the script")
                survivors.append(m.name)
                continue
            path.write_text(original.replace(m.old, m.new), encoding="utf-8")
            try:
                status, failed, seconds = run_tests(root, m.tests)
            finally:
                path.write_text(original, encoding="utf-8")
            verdict = f"killed by {', '.join(failed) or f'pytest exit {status}'}" if status != 0 else "SURVIVED"
            print(f"{m.name:<24} {verdict} ({seconds:.0f} s) — {m.meaning}")
            if status == 0:
                survivors.append(m.name)
        print(f"\n{len(mutations) - len(survivors)} of {len(mutations)} mutations killed" + (f"; survived: {', '.join(survivors)}" if survivors else ""))
        return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
