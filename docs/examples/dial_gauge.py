"""An example kincal instrument plugin: a dial (or capacitive) gauge against a fixed plane.

A gauge is clamped to the table with its plunger normal to a reference plane; a sphere of
radius ``rho`` (or a point, ``rho = 0``) carried by the tool touches it. The gauge reads the
distance from the sphere to the plane, from its zero:

    m = n · (p + R t - q) - rho + z0

with ``p, R`` the tool pose, ``t`` the sphere centre in the tool frame, ``q`` a point of the
plane and ``n`` its unit normal (base frame). One ES: the gauge's zero ``z0``.

Set-up block::

    label: z_touch
    plane_point: [0, 0, -1.2]     # q (m or quantities)
    plane_normal: [0, 0, 1]       # n (normalised)
    sphere: [0, 0, -0.05]         # t (default 0)
    sphere_radius: 5 mm           # rho (default 0: a point)
    points: [[0, 0, -1.145], [0.1, 0, -1.145]]   # tool origins (R = I)

Measurement file: columns ``sample, distance`` (metres).

Load it with ``kincal --plugins-dir docs/examples ...``, or ship it in a distribution with
the entry point ``[project.entry-points.kincal] dial_gauge = "dial_gauge"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from kincal.plugin import BlockReader, ConfigError, Instrument, Option, Parameter, Setup, hookimpl, key_path, translation_poses


@dataclass(frozen=True)
class GaugeSetup(Setup):
    """A plane, a tool sphere and the tool origins where the gauge is read."""

    plane_point: tuple[float, ...]
    plane_normal: tuple[float, ...]
    sphere: tuple[float, ...]
    sphere_radius: float
    points: tuple[tuple[float, ...], ...]


class DialGauge(Instrument[GaugeSetup]):
    """Dial gauge: ``m = n · (p + R t - q) - rho + z0``."""

    name = "dial_gauge"
    reading_size = 1
    columns = ("distance",)
    measuring_range = 12.7e-3  # a 12.7 mm (0.5 in) plunger stroke
    options = (Option("noise", "length", 1.5e-6, "1-sigma: the ±3 µm accuracy as a 2-sigma bound"),)

    def error_sources(self, label: str) -> list[Parameter]:
        """The gauge's zero ``<label>_zero``, tolerance 50 µm (set by eye against the sphere)."""
        return [Parameter(f"{label}_zero", 1, "length", 50e-6, source=label, meaning="gauge zero offset")]

    def parse_setup(self, block: dict[str, Any], where: str) -> GaugeSetup:
        reader = BlockReader(block, where, ("label", "plane_point", "plane_normal", "sphere", "sphere_radius", "points"))
        points = block.get("points")
        if not isinstance(points, list) or not points:
            raise ConfigError(f"expected a non-empty list of tool origins [x, y, z], got {points!r}", key_path(where, "points"))
        return GaugeSetup(
            label=reader.label(),
            samples=len(points),
            plane_point=reader.vector("plane_point"),
            plane_normal=reader.direction("plane_normal"),
            sphere=reader.vector("sphere", default=[0.0, 0.0, 0.0]),
            sphere_radius=reader.quantity("sphere_radius", "length", 0.0, minimum=0.0),
            points=tuple(BlockReader.vector_of(p, ("length",) * 3, key_path(where, f"points[{i}]")) for i, p in enumerate(points)),
        )

    def trajectory(self, setup: GaugeSetup) -> np.ndarray:
        return translation_poses(np.array(setup.points))

    def equation(self, setup: GaugeSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        sphere = position + rotation @ ca.DM(setup.sphere)
        return ca.dot(ca.DM(setup.plane_normal), sphere - ca.DM(setup.plane_point)) - setup.sphere_radius + errors[0]

    def noise(self, setup: GaugeSetup, readings: np.ndarray) -> np.ndarray:
        """Constant: a 1 µm digital indicator's ±3 µm accuracy read as 2 sigma, 1.5 µm."""
        return np.full((setup.samples, 1), self.settings["noise"])


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [DialGauge]
