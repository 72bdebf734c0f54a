"""A spindle touch probe measuring the centre of a calibration sphere on the table (probing cycle).

The NC's sphere-probing cycle (Heidenhain KinematicsOpt, Siemens CYCLE996, Renishaw AxiSet)
touches a sphere fixed to the table at four or five points with the probe in the spindle and
computes the sphere centre in machine coordinates; repeated at several rotary-axis positions it
shows where the rotary axes really are. The file holds each centre found minus the centre the
NC expected (the commanded position of the probe ball centre), in the tool frame's axes (on a
table-table machine the spindle does not turn: the machine's X Y Z axes):

    m = d = R^T (c + e_c - p) - (t + e_t)

(:mod:`kincal.plugin.sphere_setup`), with ``p, R`` the tool pose at the command, ``c`` the sphere
centre (base frame) and ``t`` the probe ball centre (tool frame: the probe's length and its
run-out). The centre from symmetric touches does not depend on the ball's or the sphere's
radius. Its 6 ES: the probe-ball offset ``e_t`` (3, tool frame: the probe's calibration) and
the sphere's location ``e_c`` (3, base frame).

Set-up block (experiment YAML): the sphere set-up of :mod:`kincal.plugin.sphere_setup`
(``sphere``, ``offset`` the probe ball centre, and the tool axes by ``tilt`` + ``azimuth`` +
``samples`` or ``axes``).

Measurement file: columns ``sample, x, y, z``: the centre found minus the centre expected, metres.

Instrument options: ``noise`` (1-sigma per coordinate, default 1 µm).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from kincal.plugin import Instrument, Option, Parameter, SphereInstrument, SphereSetup, hookimpl, sphere_offset


class SphereProbe(SphereInstrument):
    """Sphere centre by a spindle probe: ``m = R^T (c + e_c - p) - (t + e_t)``."""

    name = "sphere_probe"
    reading_size = 3
    columns = ("x", "y", "z")
    measuring_range = 5e-3  # ±5 mm: beyond it the probing cycle misses the sphere
    options = (
        Option("noise", "length", 1e-6, "1-sigma per coordinate of a probed sphere centre, about 1 µm"),
    )

    def error_sources(self, label: str) -> list[Parameter]:
        """The probe-ball offset (3, tool frame, 20 µm: after the probe's own calibration) and the sphere's location (3, base frame, 100 µm)."""
        entries = [(f"probe_{axis}", 20e-6, f"probe ball centre error along tool {axis}") for axis in "xyz"]
        entries += [(f"sphere_{axis}", 100e-6, f"sphere centre error along base {axis}") for axis in "xyz"]
        return self.length_errors(label, entries)

    def equation(self, setup: SphereSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        return sphere_offset(setup, position, rotation, errors[3:6], errors[0:3])

    def noise(self, setup: SphereSetup, readings: np.ndarray) -> np.ndarray:
        """Constant ``sigma`` per coordinate (option ``noise``, default 1 µm).

        Datasheet: a spindle touch probe (Renishaw OMP400, Heidenhain TS 460) repeats to
        0.25-1 µm (2-sigma) per touch; the centre of a sphere from five touches repeats to
        about 1 µm, used as 1-sigma.
        """
        return np.full((setup.samples, 3), self.settings["noise"])


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [SphereProbe]
