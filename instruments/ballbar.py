"""The double ball bar (telescoping ball bar, e.g. Renishaw QC20-W).

A bar of nominal length ``L`` joins a ball fixed to the table (centre ``c``, base frame) to a
ball carried by the tool (centre ``t`` in the tool frame); the machine moves the tool ball
round a circle of radius ``L`` about ``c`` and the bar's transducer reads the change of the
ball-to-ball distance. Measurement equation (the radial deviation):

    m = |p + R (t + e_t) - (c + e_c)| - (L + e_L)

with ``p, R`` the tool pose. Its 7 ES are those of the paper: ``e_L`` (the bar's length, i.e.
the radial measurement error), ``e_c`` (3, the table ball's location) and ``e_t`` (3, the tool
ball's location on the tool).

To first order a table-ball offset ``δ`` in the circle plane gives the classic once-per-rev
signature ``m(θ) ≈ -δ · w(θ)``, ``w = cos θ u + sin θ v`` the radial direction: a sinusoid of
amplitude ``|δ|`` with the phase of ``δ``.

Set-up block (experiment YAML)::

    label: A                     # the set-up's name
    table_ball: [0, 0, -0.9]     # c, base frame (m, or quantities like "-900 mm")
    tool_ball: [0, 0, 0]         # t, offset of the tool ball in the tool frame (default 0)
    radius: 150 mm               # L, the nominal bar length = circle radius
    plane: YZ                    # XY, YZ or ZX (default XY) — or instead:
    # normal: [1, 1, 0]          #   the circle's normal (u, v chosen by perpendicular_axes)
    samples: 51                  # readings on the circle (per run when direction is both)
    direction: ccw               # ccw (about the normal, right hand), cw, or both (default ccw)
    start_angle: 0 deg           # where the arc starts, measured from u towards v (default 0)
    end_angle: 360 deg           # where it ends (default 360 deg: the full circle)

The angle ``θ`` is measured from ``u`` towards ``v`` (``XY``: u = x, v = y; ``YZ``: u = y,
v = z; ``ZX``: u = z, v = x). A full circle has ``samples`` evenly spaced angles without
repeating the start; an arc includes both ends.

``direction: both`` measures the circle twice, as ISO 230-4 does for the circular hysteresis:
a counter-clockwise run from ``start_angle`` to ``end_angle``, then a clockwise run over the
same angles (a full circle: again from ``start_angle``, ``θ_0, θ_0 - Δ, ...``; an arc: back from
``end_angle`` to ``start_angle``). The set-up then has ``2 · samples`` readings, the ccw run's
first.

Measurement file: columns ``sample, radial``; ``radial`` is ``m`` in metres (positive: the bar
is longer than ``L``); one row per reading (``2 · samples`` rows for ``direction: both``, the
ccw run first).

Instrument options: ``noise`` (1-sigma, default 0.5 µm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from kincal.plugin import (
    BlockReader,
    ConfigError,
    Instrument,
    Option,
    Parameter,
    Setup,
    hookimpl,
    key_path,
    perpendicular_axes,
    translation_poses,
)

PLANES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "XY": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "YZ": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "ZX": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
}
SETUP_KEYS = ("label", "table_ball", "tool_ball", "radius", "plane", "normal", "samples", "direction", "start_angle", "end_angle")


@dataclass(frozen=True)
class BallbarSetup(Setup):
    """One ball-bar circle.

    Attributes:
        table_ball: ``c``, the table ball centre, base frame, m.
        tool_ball: ``t``, the tool ball centre in the tool frame, m.
        radius: ``L``, the nominal bar length, m.
        u: first in-plane axis (``θ = 0``), base frame.
        v: second in-plane axis (``θ = 90°``); ``u × v`` is the circle's normal.
        start_angle: ``θ`` of the first sample, rad.
        sweep: the signed angle travelled by the first run, rad (negative clockwise).
        full_circle: the arc is a whole turn (the start is not repeated at the end).
        runs: 1, or 2 for ``direction: both`` (the first run, then the reverse run over the
            same angles); ``samples`` counts the readings of every run.
    """

    table_ball: tuple[float, float, float]
    tool_ball: tuple[float, float, float]
    radius: float
    u: tuple[float, float, float]
    v: tuple[float, float, float]
    start_angle: float
    sweep: float
    full_circle: bool
    runs: int = 1

    def angles(self) -> np.ndarray:
        """The angle ``θ_k`` of each sample, rad: ``θ_k = θ_0 + k · sweep / (N or N - 1)`` for each run.

        ``N`` is the samples of one run; a reverse run (``runs == 2``) follows the same angles
        the other way: ``θ_0 - k · sweep / N`` on a full circle, the first run's angles reversed
        on an arc.
        """
        count = self.samples // self.runs
        steps = count if self.full_circle else count - 1
        forward = self.start_angle + self.sweep * np.arange(count) / steps
        if self.runs == 1:
            return forward
        backward = self.start_angle - self.sweep * np.arange(count) / steps if self.full_circle else forward[::-1]
        return np.concatenate([forward, backward])

    def directions(self) -> np.ndarray:
        """Per sample, the direction of travel about the normal ``u × v``: +1 counter-clockwise, -1 clockwise."""
        count = self.samples // self.runs
        first = 1.0 if self.sweep > 0 else -1.0
        return np.concatenate([np.full(count, first * (1 - 2 * run)) for run in range(self.runs)])

    def ball_positions(self) -> np.ndarray:
        """Nominal tool ball centres ``c + L (cos θ u + sin θ v)``, shape (samples, 3), m."""
        theta = self.angles()[:, None]
        return np.asarray(self.table_ball) + self.radius * (np.cos(theta) * self.u + np.sin(theta) * self.v)


class Ballbar(Instrument[BallbarSetup]):
    """Double ball bar: the radial deviation ``m = |p + R (t + e_t) - (c + e_c)| - (L + e_L)``."""

    name = "ballbar"
    reading_size = 1
    columns = ("radial",)
    measuring_range = 5e-3  # ±5 mm of transducer travel (the paper's ball bar)
    options = (
        Option(
            "noise",
            "length",
            0.5e-6,
            "1-sigma of a reading; the datasheet's system accuracy ±1 µm read as a 2-sigma bound",
        ),
    )

    def error_sources(self, label: str) -> list[Parameter]:
        """``e_L``, ``e_c`` (x, y, z) and ``e_t`` (x, y, z): the paper's 7 ball-bar ES.

        Tolerances:

        - ``<label>_length`` 2 µm: the bar is set against a calibrator (a Zerodur gauge) whose
          length is certified to about ±1 µm; twice that covers the setting.
        - ``<label>_table_ball_x|y|z`` 20 µm: the centre mount is located by touching it in
          with the machine, which has yet to be calibrated.
        - ``<label>_tool_ball_x|y|z`` 10 µm: the tool cup is centred on the spindle with a dial
          indicator, to about 10 µm.
        """
        table = [(f"table_ball_{axis}", 20e-6, f"table ball centre error along {axis}") for axis in "xyz"]
        tool = [(f"tool_ball_{axis}", 10e-6, f"tool ball offset error along tool {axis}") for axis in "xyz"]
        entries = [("length", 2e-6, "bar length error (the radial measurement error)"), *table, *tool]
        return [
            Parameter(f"{label}_{suffix}", i, "length", tolerance, source=label, meaning=meaning)
            for i, (suffix, tolerance, meaning) in enumerate(entries, start=1)
        ]

    def parse_setup(self, block: dict[str, Any], where: str) -> BallbarSetup:
        reader = BlockReader(block, where, SETUP_KEYS)
        if reader.has("plane") and reader.has("normal"):
            raise ConfigError("give either 'plane' or 'normal', not both", key_path(where, "normal"))
        if reader.has("normal"):
            u, v = perpendicular_axes(np.array(reader.direction("normal")))
        else:
            u, v = (np.array(a) for a in PLANES[reader.choice("plane", tuple(PLANES), "XY")])
        start = reader.angle("start_angle", 0.0)
        end = reader.angle("end_angle", 2.0 * math.pi)
        direction = reader.choice("direction", ("ccw", "cw", "both"), "ccw")
        sign = -1.0 if direction == "cw" else 1.0
        runs = 2 if direction == "both" else 1
        sweep = (sign * (end - start)) % (2.0 * math.pi)
        full_circle = sweep < 1e-9 or sweep > 2.0 * math.pi - 1e-9
        return BallbarSetup(
            label=reader.label(),
            samples=runs * reader.whole("samples", 3),
            table_ball=_point(reader.vector("table_ball")),
            tool_ball=_point(reader.vector("tool_ball", default=[0.0, 0.0, 0.0])),
            radius=reader.positive_length("radius"),
            u=_point(u),
            v=_point(v),
            start_angle=start,
            sweep=sign * (2.0 * math.pi if full_circle else sweep),
            full_circle=full_circle,
            runs=runs,
        )

    def trajectory(self, setup: BallbarSetup) -> np.ndarray:
        """Tool ball on the circle; tool origin ``p = ball - R t`` with ``R = I``."""
        return translation_poses(setup.ball_positions() - np.asarray(setup.tool_ball))

    def equation(self, setup: BallbarSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        e_length, e_table, e_tool = errors[0], errors[1:4], errors[4:7]
        ball = position + rotation @ (ca.DM(setup.tool_ball) + e_tool)
        return ca.norm_2(ball - (ca.DM(setup.table_ball) + e_table)) - (setup.radius + e_length)

    def noise(self, setup: BallbarSetup, readings: np.ndarray) -> np.ndarray:
        """Constant ``sigma`` (option ``noise``, default 0.5 µm).

        Datasheet: system accuracy ±1 µm (the paper's ball bar). Read as a 2-sigma bound (95 %
        of readings within it), ``sigma = 1 µm / 2 = 0.5 µm``.
        """
        return np.full((setup.samples, 1), self.settings["noise"])


def _point(values: Any) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return x, y, z


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [Ballbar]
