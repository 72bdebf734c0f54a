"""The R-test: three or four displacement sensors in a nest on the spindle reading a sphere on the table.

An R-test (ISO 10791-6 annex, ISO 230-7's method for the location errors of rotary axes) keeps
a precision sphere on the table inside a nest of flat-tipped displacement sensors held by the
spindle while the rotary axes turn and the linear axes follow. A flat sensor tip touching a
sphere reads the sphere centre's displacement along the sensor's axis exactly (the contact
point slides on the flat), so sensor ``s`` with unit direction ``n_s`` (tool frame, pointing from
the nest towards the sphere centre... any sign: it is the reading's) reads

    m_s = n_s · d,    d = R^T (c + e_c - p) - (t + e_t)

(:mod:`kincal.plugin.sphere_setup`): ``d`` the sphere centre relative to the nest centre in the
tool frame, ``p, R`` the tool pose, ``c`` the sphere centre (base frame) and ``t`` the nest centre
(tool frame). Its 6 ES: the sphere's location ``e_c`` (3, base frame: where it was clamped) and
the nest's ``e_t`` (3, tool frame: where the nest sits in the spindle).

The default nest has three sensors along the edges of a cube standing on its corner, each at
54.74 deg from the spindle axis and 120 deg apart about it (as in the usual commercial nests); the
option ``sensors: 4`` adds a fourth along the spindle axis, redundant, as some nests have.

Set-up block (experiment YAML): the sphere set-up of :mod:`kincal.plugin.sphere_setup`
(``sphere``, ``offset`` the nest centre, and the tool axes by ``tilt`` + ``azimuth`` + ``samples`` or
``axes``).

Measurement file: columns ``sample, s1, s2, s3[, s4]``: each sensor's reading, metres.

Instrument options: ``noise`` (1-sigma per sensor, default 0.5 µm); ``sensors`` (3 or 4, default 3).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from kincal.plugin import ConfigError, Instrument, Option, Parameter, SphereInstrument, SphereSetup, hookimpl, sphere_offset

CORNER = math.acos(1.0 / math.sqrt(3.0))
"""54.74 deg: the angle of a cube's edge from its diagonal (the spindle axis)."""


def sensor_directions(count: int) -> np.ndarray:
    """The nest's unit sensor directions (count, 3), tool frame: three cube edges about the spindle axis, then the axis itself."""
    angles = np.radians([0.0, 120.0, 240.0])
    edges = np.column_stack([math.sin(CORNER) * np.cos(angles), math.sin(CORNER) * np.sin(angles), np.full(3, math.cos(CORNER))])
    return np.vstack([edges, [[0.0, 0.0, 1.0]]])[:count]


class RTest(SphereInstrument):
    """R-test: ``m_s = n_s · (R^T (c + e_c - p) - (t + e_t))`` per sensor ``s``."""

    name = "r_test"
    reading_size = 3
    columns = ("s1", "s2", "s3")
    measuring_range = 2e-3  # ±2 mm: the sensors' stroke
    options = (
        Option("noise", "length", 0.5e-6, "1-sigma per sensor: the datasheet repeatability of the R-test's sensors, about 0.5 µm"),
        Option("sensors", "ratio", 3.0, "3 or 4 sensors in the nest (the fourth along the spindle axis)"),
    )

    def __init__(self, options: dict[str, Any], where: str) -> None:
        super().__init__(options, where)
        count = self.settings["sensors"]
        if count not in (3.0, 4.0):
            raise ConfigError(f"an R-test nest has 3 or 4 sensors, got {count:g}; accepted: 3, 4", f"{where}.sensors" if where else "sensors")
        if count == 4.0:  # the class attributes are shared: an instance with four sensors has its own
            self.reading_size = 4
            self.columns = ("s1", "s2", "s3", "s4")
        self.directions = sensor_directions(int(count))

    def kinds(self) -> tuple[str, ...]:  # type: ignore[override]  # per instance: 3 or 4 columns
        return ("length",) * self.reading_size

    def error_sources(self, label: str) -> list[Parameter]:
        """The sphere's location (3, base frame, 100 µm: clamped by eye, centred with a probe) and the nest's (3, tool frame, 50 µm)."""
        entries = [(f"sphere_{axis}", 100e-6, f"sphere centre error along base {axis}") for axis in "xyz"]
        entries += [(f"nest_{axis}", 50e-6, f"nest centre error along tool {axis}") for axis in "xyz"]
        return self.length_errors(label, entries)

    def equation(self, setup: SphereSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        return ca.DM(self.directions) @ sphere_offset(setup, position, rotation, errors[0:3], errors[3:6])

    def noise(self, setup: SphereSetup, readings: np.ndarray) -> np.ndarray:
        """Constant ``sigma`` per sensor (option ``noise``, default 0.5 µm).

        Datasheet: the R-test's displacement sensors (LVDT or capacitive) repeat to about 0.5 µm
        (1-sigma) over their ±2 mm stroke.
        """
        return np.full((setup.samples, self.reading_size), self.settings["noise"])


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [RTest]
