"""The touch probe of a 3-D printer's bed (BLTouch, inductive or piezo probe): where it triggers on a plane.

The machine takes the probe down over a point of the bed and the NC records the height at which
the probe triggers. The bed is a plane ``z = h + tan(θ_x) x + tan(θ_y) y`` (base frame) of which
only a nominal height ``h0`` is known: its height and tilt are the probe's own error sources, with
the probe's trigger offset and its tip's location on the tool.

The commanded poses of a set-up are the nominal contacts: the tool pose (``R = I``) that puts the
probe tip ``t`` (tool frame) on the nominal plane over each probed point. The reading is how much
higher than that command the probe triggered (the firmware's "probed height"):

    m = (h0 + e_h) + tan(θ_x0 + e_θx) · s_x + tan(θ_y0 + e_θy) · s_y + e_z - s_z
    s = p + R (t + (e_x, e_y, 0))

with ``p, R`` the tool pose at the command, ``s`` the probe tip, ``e_z`` the trigger offset (the
probe triggers with its tip ``e_z`` above the surface). Its 6 ES: ``e_z``, ``e_x``, ``e_y``,
``e_h``, ``e_θx``, ``e_θy``. The trigger offset and the plane height move every reading alike:
one of them is always merged into the other by the pruning (a probe measures heights relative to
its own trigger point).

The reading is evaluated at the commanded pose: the probe triggers ``m`` lower or higher, after
a vertical move the machine makes with its own small errors, which changes the tip's position by
(the machine's error in that move) × ``m``: about 1e-4 × 100 µm = 10 nm, below the probe's noise.

Set-up block (experiment YAML)::

    label: bed                       # the set-up's name
    probe: [0.025, 0, -0.002]        # t, the probe tip in the tool frame (m or quantities; default 0)
    plane_height: -0.495             # h0, the bed's nominal z at x = y = 0, base frame
    plane_tilt: [0 deg, 0 deg]       # θ_x0, θ_y0: the nominal slopes along x and y (default 0)
    points:                          # the probed points: [x, y] of the tip, base frame — or
      - [0.0, 0.0]
      - [0.05, 0.0]
    # grid:                          #   a grid of them, x varying fastest:
    #   center: [0, 0]
    #   size: [0.12, 0.12]           #   the box's edges
    #   shape: [5, 5]
    #   radius: 60 mm                #   keep only the points within this distance of the centre
                                     #   (a round bed; optional)

Measurement file: columns ``sample, height``: the trigger height relative to the command, metres.

Instrument options: ``noise`` (1-sigma, default 5 µm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from kincal.plugin import BlockReader, ConfigError, Instrument, Option, Parameter, Setup, hookimpl, key_path, translation_poses

SETUP_KEYS = ("label", "probe", "plane_height", "plane_tilt", "points", "grid")
GRID_KEYS = ("center", "size", "shape", "radius")


@dataclass(frozen=True)
class ProbeSetup(Setup):
    """One probing of a bed plane.

    Attributes:
        probe: ``t``, the probe tip in the tool frame, m.
        plane_height: ``h0``, the nominal z of the plane at x = y = 0, base frame, m.
        plane_tilt: ``(θ_x0, θ_y0)``, the nominal slopes along x and y, rad.
        points: the probed points ``(x, y)`` of the tip, base frame, m.
    """

    probe: tuple[float, float, float]
    plane_height: float
    plane_tilt: tuple[float, float]
    points: tuple[tuple[float, float], ...]

    def surface(self, xy: np.ndarray) -> np.ndarray:
        """The nominal plane's z at points (N, 2): ``h0 + tan(θ_x0) x + tan(θ_y0) y``, m."""
        return self.plane_height + math.tan(self.plane_tilt[0]) * xy[:, 0] + math.tan(self.plane_tilt[1]) * xy[:, 1]


class TouchProbe(Instrument[ProbeSetup]):
    """Touch probe on a plane of unknown height and tilt: ``m = h + tan θ_x s_x + tan θ_y s_y + e_z - s_z``."""

    name = "touch_probe"
    reading_size = 1
    columns = ("height",)
    measuring_range = 10e-3  # ±10 mm: beyond it the probe has crashed into the bed or missed it
    options = (
        Option("noise", "length", 5e-6, "1-sigma of a trigger height: the repeatability of a BLTouch-class probe, about 5 µm"),
    )

    def error_sources(self, label: str) -> list[Parameter]:
        """The trigger offset, the tip's x/y on the tool, the plane's height and its two tilts.

        Tolerances:

        - ``<label>_trigger`` 100 µm: the trigger height after the usual paper-sheet Z-offset setting;
        - ``<label>_probe_x|y`` 200 µm: the probe's location on the effector, from drawings;
        - ``<label>_plane_height`` 500 µm: the bed's height from the machine's drawings;
        - ``<label>_plane_tilt_x|y`` 2 mrad: a bed levelled by hand to about 0.4 mm over 200 mm.
        """
        entries = [
            ("trigger", "length", 100e-6, "trigger offset: the probe triggers with its tip this far above the surface"),
            ("probe_x", "length", 200e-6, "probe tip offset error along tool x"),
            ("probe_y", "length", 200e-6, "probe tip offset error along tool y"),
            ("plane_height", "length", 500e-6, "bed plane height error at x = y = 0"),
            ("plane_tilt_x", "angle", 2e-3, "bed plane tilt: its slope along x"),
            ("plane_tilt_y", "angle", 2e-3, "bed plane tilt: its slope along y"),
        ]
        return [
            Parameter(f"{label}_{suffix}", i, kind, tolerance, source=label, meaning=meaning)
            for i, (suffix, kind, tolerance, meaning) in enumerate(entries, start=1)
        ]

    def parse_setup(self, block: dict[str, Any], where: str) -> ProbeSetup:
        reader = BlockReader(block, where, SETUP_KEYS)
        if reader.has("points") == reader.has("grid"):
            raise ConfigError("give the probed points as exactly one of 'points' or 'grid'", where)
        points = _points(block["points"], key_path(where, "points")) if reader.has("points") else _grid(reader.mapping("grid", GRID_KEYS))
        tilt_x, tilt_y = reader.vector("plane_tilt", ("angle", "angle"), default=[0.0, 0.0])
        for value, axis in ((tilt_x, "x"), (tilt_y, "y")):
            if abs(value) >= math.radians(45.0):
                raise ConfigError(f"a bed tilt of {math.degrees(value):.3g} deg along {axis} is not a bed; expected less than 45 deg",
                                  key_path(where, "plane_tilt"))
        tx, ty, tz = reader.vector("probe", default=[0.0, 0.0, 0.0])
        return ProbeSetup(
            label=reader.label(), samples=len(points), probe=(tx, ty, tz), plane_height=reader.quantity("plane_height", "length"),
            plane_tilt=(tilt_x, tilt_y), points=points,
        )

    def trajectory(self, setup: ProbeSetup) -> np.ndarray:
        """The nominal contacts: tool origin ``p = (x, y, z_plane(x, y)) - t`` with ``R = I``."""
        xy = np.array(setup.points)
        tips = np.column_stack([xy, setup.surface(xy)])
        return translation_poses(tips - np.asarray(setup.probe))

    def equation(self, setup: ProbeSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        e_trigger, e_x, e_y, e_height, e_tilt_x, e_tilt_y = (errors[i] for i in range(6))
        tip = position + rotation @ (ca.DM(setup.probe) + ca.vertcat(e_x, e_y, 0.0))
        surface = (setup.plane_height + e_height + ca.tan(setup.plane_tilt[0] + e_tilt_x) * tip[0]
                   + ca.tan(setup.plane_tilt[1] + e_tilt_y) * tip[1])
        return surface + e_trigger - tip[2]

    def noise(self, setup: ProbeSetup, readings: np.ndarray) -> np.ndarray:
        """Constant ``sigma`` (option ``noise``, default 5 µm).

        Datasheet: a BLTouch's repeatability is given as a standard deviation of about 5 µm
        (inductive probes are typically 5-10 µm, piezo probes a few µm); it is used as 1-sigma.
        """
        return np.full((setup.samples, 1), self.settings["noise"])


def _points(value: object, where: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"expected a non-empty list of [x, y] points, got {value!r}", where)
    points = []
    for i, point in enumerate(value):
        x, y = BlockReader.vector_of(point, ("length", "length"), f"{where}[{i}]")
        points.append((x, y))
    return tuple(points)


def _grid(reader: BlockReader) -> tuple[tuple[float, float], ...]:
    center = np.array(reader.vector("center", ("length", "length")))
    size = np.array(reader.vector("size", ("length", "length")))
    shape = reader.wholes("shape", 2, 1)
    axes = [c + (s * (np.arange(n) / (n - 1) - 0.5) if n > 1 else np.zeros(1)) for c, s, n in zip(center, size, shape)]
    ys, xs = np.meshgrid(axes[1], axes[0], indexing="ij")
    points = np.column_stack([xs.ravel(), ys.ravel()])
    if reader.has("radius"):
        radius = reader.positive_length("radius")
        points = points[np.linalg.norm(points - center, axis=1) <= radius + 1e-12]
        if not len(points):
            raise ConfigError(f"no grid point lies within {radius * 1e3:g} mm of the centre", key_path(reader.where, "radius"))
    return tuple((float(x), float(y)) for x, y in points)


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [TouchProbe]
