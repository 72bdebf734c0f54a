"""Do the readings fit the model? Checks that say when the data look wrong, the likely cause and the fix.

Each check returns sentences (empty when the data pass):

- :func:`check_units`, first, before anything is fitted, for set-ups given by ``postures``: an
  error (:class:`kincal.errors.UnitError`, one line) when a revolute joint with limits reaches
  beyond ±2π (degrees read as radians), or when the readings spread about 1000 times more, or
  less, than the nominal machine moves its tool (mm read as m, or m as mm): a fit on such data
  only fails later, at length, with advice about something else;
- :func:`unit_and_column_checks`, before the fit: the readings mirrored (two of the x, y, z
  columns swapped, or one negated) fit far better than as given (the RMS residual of a
  closed-form registration of the nominal target points,
  :func:`kincal.plugin.registration.register_target`, of the readings and of their mirror
  image; a rotation cannot turn one into the other, and every swap of two columns is the same
  mirror up to a rotation); an unlimited (continuous) joint's values beyond ±2π;
- :func:`fit_checks`, after the fit: a residual ratio ``s`` above :data:`RESIDUAL_RATIO_LIMIT`
  with the declared noise; more than :data:`REJECTED_SHARE_LIMIT` of the samples rejected by a
  robust loss; an actuated joint outside its URDF limits on more than
  :data:`OUTSIDE_SHARE_LIMIT` of a postures file's rows.

``--strict`` makes any warning among them an error (:class:`kincal.errors.DataCheckError`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from kincal.errors import UnitError
from kincal.identification.measurement_model import SetupModel
from kincal.plugin.registration import register_target

if TYPE_CHECKING:
    from kincal.identification.experiment import SetupEntry
    from kincal.identification.pipeline import Identification
    from kincal.model.machine import Machine

RESIDUAL_RATIO_LIMIT = 10.0
REJECTED_SHARE_LIMIT = 0.1
OUTSIDE_SHARE_LIMIT = 0.1
UNIT_RATIO = 30.0
"""A spread ratio beyond this (or below its inverse) is read as a unit mix-up (1000 for mm/m)."""
SWAP_GAIN = 3.0
"""The mirrored readings must fit this many times better to be reported."""


def _registration_rms(tool_poses: np.ndarray, measured: np.ndarray) -> float:
    """RMS distance of the measured points to the registered nominal target points."""
    instrument, target = register_target(tool_poses, measured)
    predicted = (instrument @ tool_poses @ target)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((predicted - measured) ** 2, axis=1))))


def check_units(entries: list[SetupEntry], models: list[SetupModel], machine: Machine) -> None:
    """Refuse ``postures`` set-ups whose units are plainly wrong, before anything is fitted.

    Raises:
        UnitError: a revolute joint with limits reaching beyond ±2π (degrees read as radians; the
            joints named, the largest first), or target positions spreading more than
            :data:`UNIT_RATIO` times, or less than its inverse, what the nominal machine moves its
            tool (mm read as m, or m as mm). One line, naming the file and the option to give.
    """
    for entry, model in zip(entries, models):
        if entry.postures is None:
            continue
        where = str(entry.postures.measurements.path)
        beyond = []
        for name, values in zip(machine.actuated, entry.postures.q.T):
            joint = machine.joint(name)
            largest = float(np.max(np.abs(values)))
            if joint.type == "revolute" and joint.limits is not None and largest > 2.0 * math.pi + 1e-9:
                beyond.append((largest, name))
        if beyond:
            beyond.sort(reverse=True)
            shown = ", ".join(f"'{name}' {largest:.4g} rad" for largest, name in beyond[:3]) + (", ..." if len(beyond) > 3 else "")
            joints = "a revolute joint reaches" if len(beyond) == 1 else f"{len(beyond)} revolute joints reach"
            raise UnitError(f"{joints} beyond ±2π ({shown}): degrees read as radians; give --angle-unit deg (in an experiment file: angle_unit: deg)", where)
        if entry.readings is None or entry.readings.shape[1] < 3:
            continue
        measured = entry.readings[:, :3]
        nominal = model.poses[:, :3, 3]  # the tool's origin: a wrong unit would also blow up a registered target offset
        spread_measured = float(np.sqrt(np.mean(np.sum((measured - measured.mean(axis=0)) ** 2, axis=1))))
        spread_nominal = float(np.sqrt(np.mean(np.sum((nominal - nominal.mean(axis=0)) ** 2, axis=1))))
        if spread_nominal > 0.0 and spread_measured > 0.0:
            ratio = spread_measured / spread_nominal
            if ratio > UNIT_RATIO or ratio < 1.0 / UNIT_RATIO:
                likely = "millimetres read as metres; give --length-unit mm (in an experiment file: length_unit: mm)" if ratio > 1 else (
                    "metres read as millimetres; give --length-unit m (length_unit: m)")
                times = f"{ratio:,.0f}" if ratio > 1 else f"{ratio:.2g}"
                raise UnitError(
                    f"the target positions spread {times} times as far as the nominal tool ({spread_measured:.3g} m against "
                    f"{spread_nominal:.3g} m RMS): {likely}", where,
                )


def unit_and_column_checks(entry: SetupEntry, model: SetupModel) -> list[str]:
    """The column check of a ``postures`` set-up before the fit (the module docstring); units are :func:`check_units`'s."""
    if entry.postures is None or entry.readings is None or entry.readings.shape[1] < 3:
        return []
    where = str(entry.postures.measurements.path)
    problems = []
    measured = entry.readings[:, :3]
    poses = model.poses
    as_given = _registration_rms(poses, measured)
    mirrored = _registration_rms(poses, measured[:, [1, 0, 2]])
    if mirrored * SWAP_GAIN < as_given:
        problems.append(
            f"{where}: the readings look mirrored (two of the x, y, z columns swapped, or one negated): mirrored, they fit the machine "
            f"{as_given / max(mirrored, 1e-300):.3g} times better ({mirrored * 1e3:.4g} mm against {as_given * 1e3:.4g} mm RMS after "
            "registration); check the column order and signs"
        )
    return problems


def joint_unit_checks(entry: SetupEntry, model: SetupModel, actuated: tuple[str, ...], kinds: list[str], machine: Machine | None = None) -> list[str]:
    """A revolute joint of a ``postures`` file with values beyond ±2π: degrees read as radians?

    A joint with limits (``machine`` given) is :func:`check_units`'s error and not repeated here;
    an unlimited (continuous) joint may turn more than once, so it is only a warning.
    """
    if entry.postures is None:
        return []
    problems = []
    for name, kind, values in zip(actuated, kinds, entry.postures.q.T):
        largest = float(np.max(np.abs(values)))
        if machine is not None and machine.joint(name).limits is not None:
            continue
        if kind == "revolute" and largest > 2.0 * math.pi + 1e-9:
            problems.append(
                f"{entry.postures.measurements.path}: joint '{name}' reaches {largest:.4g} rad, beyond ±2π: degrees read as radians? "
                "(give --angle-unit deg, or angle_unit: deg)"
            )
    return problems


def fit_checks(result: Identification) -> list[str]:
    """The checks after the fit (the module docstring)."""
    problems = []
    s = result.residual_ratio
    if s > RESIDUAL_RATIO_LIMIT:
        problems.append(
            f"the data do not fit the model: the weighted residuals are {s:.3g} times the declared noise (residual ratio s, 1 when the "
            "noise model is right, above 10 here): check the units and the column order of the measurement files, the instrument's "
            "noise figure, and the joint values"
        )
    samples = result.model.sample_count
    rejected = int((~result.inliers).sum())
    if samples and rejected / samples > REJECTED_SHARE_LIMIT:
        problems.append(
            f"the {result.options.loss} loss rejected {rejected} of {samples} samples ({100 * rejected / samples:.0f} %): so many outliers "
            "mean the model or the data are wrong, not a few bad readings"
        )
    machine = result.experiment.machine
    for entry in result.experiment.setups:
        if entry.postures is None:
            continue
        for i, name in enumerate(machine.actuated):
            limits = machine.joint(name).limits
            if limits is None:
                continue
            values = entry.postures.q[:, i]
            outside = int(np.sum((values < limits[0] - 1e-9) | (values > limits[1] + 1e-9)))
            if outside / len(values) > OUTSIDE_SHARE_LIMIT:
                problems.append(
                    f"{entry.postures.measurements.path}: joint '{name}' is outside its URDF limits on {outside} of {len(values)} rows: "
                    "a wrong unit, a wrong column, or another robot's file"
                )
    return problems
