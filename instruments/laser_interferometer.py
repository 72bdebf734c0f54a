"""The laser interferometer (linear measurement, e.g. Renishaw XL-80, ISO 230-2 positioning test).

The laser head is fixed; its beam runs along a nominal direction ``d0``; a retroreflector on
the tool (offset ``t`` in the tool frame) moves along the beam and the counter reads its
displacement from the datum ``o``, the first target position of the set-up. Measurement
equation:

    m = (1 + s) · d(a1, a2) · (p + R t - o) + z0
    d(a1, a2) = cos(a2) (cos(a1) d0 + sin(a1) e1) + sin(a2) e2

with ``p, R`` the tool pose and ``(d0, e1, e2)`` right-handed orthonormal (``e1, e2`` from
:func:`kincal.plugin.instrument.perpendicular_axes`). The beam direction ``d`` is ``d0`` tilted by
``a1`` towards ``e1``, then by ``a2`` towards ``e2``: the misalignment that causes the cosine
error (a displacement ``D`` along ``d0`` reads ``D cos(a1) cos(a2)``). Its 4 ES: ``a1, a2``,
the zero offset ``z0`` and the scale error ``s`` (the wavelength compensation).

On a straight line along ``d0`` the angles act only at second order (``M`` columns near 0)
unless the machine also moves across the beam; kincal's pruning drops them then.

Set-up block (experiment YAML)::

    label: X_line                # the set-up's name
    start: [-0.19, 0, -0.9]      # o, the first target position, base frame (m or quantities)
    direction: [1, 0, 0]         # d0, the beam direction (normalised)
    length: 380 mm               # distance from the first to the last target
    samples: 11                  # targets per run, evenly spaced
    bidirectional: true          # a forward run then a backward run (ISO 230-2 style), so
                                 # the file has 2 x samples rows (default false)
    target: [0, 0, 0]            # t, the retroreflector's offset in the tool frame (default 0)

Measurement file: columns ``sample, displacement``; ``displacement`` is ``m`` in metres.

Instrument options: ``noise`` (ratio, default 0.25 ppm) and ``noise_floor`` (length, default
1 nm): ``sigma = noise · |m| + noise_floor``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from kincal.plugin import BlockReader, Instrument, Option, Parameter, Setup, hookimpl, perpendicular_axes, translation_poses

SETUP_KEYS = ("label", "start", "direction", "length", "samples", "bidirectional", "target")


@dataclass(frozen=True)
class InterferometerSetup(Setup):
    """One interferometer line.

    Attributes:
        start: ``o``, the first target position (the datum), base frame, m.
        direction: ``d0``, the nominal beam direction (unit).
        e1: first axis normal to the beam (tilt ``a1`` is towards it).
        e2: second axis normal to the beam, ``d0 × e1``.
        length: distance from the first to the last target, m.
        targets: targets per run.
        bidirectional: a backward run follows the forward one (``samples = 2 · targets``).
        target: ``t``, the reflector's offset in the tool frame, m.
    """

    start: tuple[float, float, float]
    direction: tuple[float, float, float]
    e1: tuple[float, float, float]
    e2: tuple[float, float, float]
    length: float
    targets: int
    bidirectional: bool
    target: tuple[float, float, float]

    def distances(self) -> np.ndarray:
        """Nominal distance of each sample's target from the datum, m, in measuring order."""
        forward = self.length * np.arange(self.targets) / (self.targets - 1)
        return np.concatenate([forward, forward[::-1]]) if self.bidirectional else forward


class LaserInterferometer(Instrument[InterferometerSetup]):
    """Laser interferometer: ``m = (1 + s) d(a1, a2) · (p + R t - o) + z0``."""

    name = "laser_interferometer"
    reading_size = 1
    columns = ("displacement",)
    measuring_range = 80.0  # linear range of a typical head (XL-80: 80 m)
    options = (
        Option("noise", "ratio", 0.25e-6, "1-sigma per metre of displacement: the ±0.5 ppm accuracy as a 2-sigma bound"),
        Option("noise_floor", "length", 1e-9, "1-sigma added to every reading: the counter's 1 nm resolution"),
    )

    def error_sources(self, label: str) -> list[Parameter]:
        """The beam tilts ``a1, a2``, zero offset ``z0`` and scale ``s``.

        Tolerances:

        - ``<label>_tilt_1``, ``<label>_tilt_2`` 0.2 mrad: the beam is aligned by the near /
          far target method to about 0.1 mm over 0.5 m of travel.
        - ``<label>_zero`` 50 µm: the counter is zeroed at the datum, so ``z0`` takes the
          uncalibrated machine's position error there (tens of µm).
        - ``<label>_scale`` 5 ppm: the refractive index of air changes by 1 ppm per 1 °C or per
          2.7 hPa; a weather station off by a few °C gives a few ppm.
        """
        entries = [
            ("tilt_1", "angle", 0.2e-3, "beam tilt towards e1 (cosine error)"),
            ("tilt_2", "angle", 0.2e-3, "beam tilt towards e2 (cosine error)"),
            ("zero", "length", 50e-6, "zero offset of the counter at the datum"),
            ("scale", "ratio", 5e-6, "scale error (wavelength compensation)"),
        ]
        return [
            Parameter(f"{label}_{suffix}", i, kind, tolerance, source=label, meaning=meaning)
            for i, (suffix, kind, tolerance, meaning) in enumerate(entries, start=1)
        ]

    def parse_setup(self, block: dict[str, Any], where: str) -> InterferometerSetup:
        reader = BlockReader(block, where, SETUP_KEYS)
        direction = reader.direction("direction")
        e1, e2 = perpendicular_axes(np.array(direction))
        targets = reader.whole("samples", 2)
        bidirectional = reader.boolean("bidirectional", False)
        x, y, z = reader.vector("target", default=[0.0, 0.0, 0.0])
        sx, sy, sz = reader.vector("start")
        return InterferometerSetup(
            label=reader.label(),
            samples=2 * targets if bidirectional else targets,
            start=(sx, sy, sz),
            direction=direction,
            e1=(float(e1[0]), float(e1[1]), float(e1[2])),
            e2=(float(e2[0]), float(e2[1]), float(e2[2])),
            length=reader.positive_length("length"),
            targets=targets,
            bidirectional=bidirectional,
            target=(x, y, z),
        )

    def trajectory(self, setup: InterferometerSetup) -> np.ndarray:
        """Targets ``o + D_k d0`` (forward, then backward); tool origin ``p = target - R t``, ``R = I``."""
        targets = np.asarray(setup.start) + setup.distances()[:, None] * np.asarray(setup.direction)
        return translation_poses(targets - np.asarray(setup.target))

    def equation(self, setup: InterferometerSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        a1, a2, zero, scale = errors[0], errors[1], errors[2], errors[3]
        d0, e1, e2 = ca.DM(setup.direction), ca.DM(setup.e1), ca.DM(setup.e2)
        beam = ca.cos(a2) * (ca.cos(a1) * d0 + ca.sin(a1) * e1) + ca.sin(a2) * e2
        reflector = position + rotation @ ca.DM(setup.target)
        return (1 + scale) * ca.dot(beam, reflector - ca.DM(setup.start)) + zero

    def noise(self, setup: InterferometerSetup, readings: np.ndarray) -> np.ndarray:
        """``sigma = 0.25 ppm · |m| + 1 nm`` (options ``noise``, ``noise_floor``).

        Datasheet: linear measurement accuracy ±0.5 ppm over the environmental range (XL-80,
        with its weather station), read as a 2-sigma bound: ``0.5 ppm / 2 = 0.25 ppm`` of the
        distance from the datum (``|m|``). The 1 nm floor is the counter's resolution, so a
        reading at the datum is not given zero noise.
        """
        return self.settings["noise"] * np.abs(readings) + self.settings["noise_floor"]


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [LaserInterferometer]
