"""The laser tracker (e.g. Leica AT960), measuring a reflector carried by the tool.

The tracker stands at a pose ``(R_T, p_T)`` in the machine's base frame and measures the 3-D
position of a spherically mounted reflector (SMR) in its own frame. Measurement equation:

    m = R_T^T (p + R (r + e_r) - p_T)
    p_T = p_T0 + e_p,   R_T = R_T0 · Rx(e_rx) Ry(e_ry) Rz(e_rz)

with ``p, R`` the tool pose, ``(R_T0, p_T0)`` the nominal tracker pose, ``r`` the reflector's
offset in the tool frame. Its 9 ES: the tracker's location ``e_p`` (3) and orientation
``e_rx, e_ry, e_rz`` (3), and the reflector's location on the tool ``e_r`` (3).

Set-up block (experiment YAML)::

    label: cloud                     # the set-up's name
    tracker_position: [2.0, 0, -0.5] # p_T0, base frame (m or quantities)
    tracker_rpy: [0, 0, 180 deg]     # R_T0 = Rz(yaw) Ry(pitch) Rx(roll), as in URDF (default 0)
    reflector: [0, 0, 0.05]          # r, the SMR's offset in the tool frame (default 0)
    points:                          # the tool poses: a list of [x, y, z] (R = I) or
      - [0.1, 0.0, -0.9]             #   [x, y, z, roll, pitch, yaw] (R = rpy, as URDF) — or
      - [0.1, 0.1, -0.9, 0, 0, 10 deg]
    # grid:                          #   a grid of tool origins (R = I), x varying fastest:
    #   center: [0, 0, -0.9]
    #   size: [0.38, 0.38, 0.76]     #   the box's edges; a shape of 1 puts the point mid-edge
    #   shape: [3, 3, 4]

The set-up has one sample per point (``nx · ny · nz`` for a grid).

Measurement file: columns ``sample, x, y, z``: the reflector in the tracker frame, metres.

Instrument options: ``noise`` (length, default 7.5 µm) and ``noise_per_metre`` (ratio, default
3 µm/m): ``sigma = noise + noise_per_metre · |m|`` per coordinate.
"""

from __future__ import annotations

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
    rot_x,
    rot_y,
    rot_z,
    rpy_matrix,
)

SETUP_KEYS = ("label", "tracker_position", "tracker_rpy", "reflector", "points", "grid")
GRID_KEYS = ("center", "size", "shape")
POSE_KINDS = ("length",) * 3 + ("angle",) * 3


@dataclass(frozen=True)
class TrackerSetup(Setup):
    """One cloud of tracker points.

    Attributes:
        tracker_position: ``p_T0``, base frame, m.
        tracker_rpy: roll, pitch, yaw of ``R_T0`` (URDF convention), rad.
        reflector: ``r``, the reflector's offset in the tool frame, m.
        poses: the tool poses as ``(x, y, z, roll, pitch, yaw)``, m and rad.
    """

    tracker_position: tuple[float, float, float]
    tracker_rpy: tuple[float, float, float]
    reflector: tuple[float, float, float]
    poses: tuple[tuple[float, ...], ...]


class LaserTracker(Instrument[TrackerSetup]):
    """Laser tracker: ``m = R_T^T (p + R (r + e_r) - p_T)``."""

    name = "laser_tracker"
    reading_size = 3
    columns = ("x", "y", "z")
    measuring_range = 40.0  # largest coordinate: a 40 m radius of measurement volume
    options = (
        Option("noise", "length", 7.5e-6, "1-sigma per coordinate at the tracker: half the MPE's 15 µm"),
        Option("noise_per_metre", "ratio", 3e-6, "1-sigma growth with distance: half the MPE's 6 µm/m"),
    )

    def error_sources(self, label: str) -> list[Parameter]:
        """The tracker's location (3) and orientation (3), and the reflector's location (3).

        Tolerances:

        - ``<label>_tracker_x|y|z`` 1 mm and ``<label>_tracker_rx|ry|rz`` 1 mrad: the nominal
          pose comes from a best fit of the tracker to reference points before the test,
          good to about 1 mm and 1 mrad; a rougher guess must be refined first, because the
          identification linearises about the nominal pose.
        - ``<label>_reflector_x|y|z`` 50 µm: the SMR nest's location on the tool, from drawings.
        """
        entries = [(f"tracker_{a}", "length", 1e-3, f"tracker location error along base {a}") for a in "xyz"]
        entries += [(f"tracker_r{a}", "angle", 1e-3, f"tracker orientation error about its {a}") for a in "xyz"]
        entries += [(f"reflector_{a}", "length", 50e-6, f"reflector offset error along tool {a}") for a in "xyz"]
        return [
            Parameter(f"{label}_{suffix}", i, kind, tolerance, source=label, meaning=meaning)
            for i, (suffix, kind, tolerance, meaning) in enumerate(entries, start=1)
        ]

    def parse_setup(self, block: dict[str, Any], where: str) -> TrackerSetup:
        reader = BlockReader(block, where, SETUP_KEYS)
        if reader.has("points") == reader.has("grid"):
            raise ConfigError("give the tool poses as exactly one of 'points' or 'grid'", where)
        poses = _points(block["points"], key_path(where, "points")) if reader.has("points") else _grid(reader.mapping("grid", GRID_KEYS))
        px, py, pz = reader.vector("tracker_position")
        roll, pitch, yaw = reader.vector("tracker_rpy", ("angle",) * 3, default=[0.0, 0.0, 0.0])
        rx, ry, rz = reader.vector("reflector", default=[0.0, 0.0, 0.0])
        return TrackerSetup(
            label=reader.label(),
            samples=len(poses),
            tracker_position=(px, py, pz),
            tracker_rpy=(roll, pitch, yaw),
            reflector=(rx, ry, rz),
            poses=poses,
        )

    def trajectory(self, setup: TrackerSetup) -> np.ndarray:
        """The listed poses: origin ``(x, y, z)``, rotation ``Rz(yaw) Ry(pitch) Rx(roll)``."""
        poses = np.tile(np.eye(4), (setup.samples, 1, 1))
        for pose, (x, y, z, roll, pitch, yaw) in zip(poses, setup.poses):
            pose[:3, :3] = rpy_matrix(roll, pitch, yaw)
            pose[:3, 3] = (x, y, z)
        return poses

    def equation(self, setup: TrackerSetup, position: ca.SX, rotation: ca.SX, errors: ca.SX) -> ca.SX:
        tracker_rotation = ca.DM(rpy_matrix(*setup.tracker_rpy)) @ rot_x(errors[3]) @ rot_y(errors[4]) @ rot_z(errors[5])
        tracker_position = ca.DM(setup.tracker_position) + errors[0:3]
        reflector = position + rotation @ (ca.DM(setup.reflector) + errors[6:9])
        return tracker_rotation.T @ (reflector - tracker_position)

    def noise(self, setup: TrackerSetup, readings: np.ndarray) -> np.ndarray:
        """``sigma = 7.5 µm + 3 µm/m · distance`` per coordinate (options ``noise``, ``noise_per_metre``).

        Datasheet: MPE of a point ``U_xyz = ±(15 µm + 6 µm/m)`` (Leica AT960), whose notes say
        typical errors are half the MPE; so ``sigma = (15 µm + 6 µm/m · distance) / 2``, the
        distance being the tracker-to-reflector range ``|m|``. It is applied to each of x, y, z
        (an isotropic model: a tracker's angular noise is in truth larger than its radial one).
        """
        distance = np.linalg.norm(readings, axis=1, keepdims=True)
        sigma = self.settings["noise"] + self.settings["noise_per_metre"] * distance
        return np.repeat(sigma, self.reading_size, axis=1)


def _points(value: object, where: str) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"expected a non-empty list of [x, y, z] or [x, y, z, roll, pitch, yaw], got {value!r}", where)
    poses = []
    for i, point in enumerate(value):
        if not isinstance(point, (list, tuple)) or len(point) not in (3, 6):
            raise ConfigError(f"expected [x, y, z] or [x, y, z, roll, pitch, yaw], got {point!r}", f"{where}[{i}]")
        pose = BlockReader.vector_of(point, POSE_KINDS[: len(point)], f"{where}[{i}]")
        poses.append((*pose, 0.0, 0.0, 0.0) if len(pose) == 3 else pose)
    return tuple(poses)


def _grid(reader: BlockReader) -> tuple[tuple[float, ...], ...]:
    center = np.array(reader.vector("center"))
    size = np.array(reader.vector("size"))
    shape = reader.wholes("shape", 3, 1)
    axes = [c + (s * (np.arange(n) / (n - 1) - 0.5) if n > 1 else np.zeros(1)) for c, s, n in zip(center, size, shape)]
    zs, ys, xs = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return tuple((float(x), float(y), float(z), 0.0, 0.0, 0.0) for x, y, z in zip(xs.ravel(), ys.ravel(), zs.ravel()))


@hookimpl
def kincal_instruments() -> list[type[Instrument]]:
    return [LaserTracker]
