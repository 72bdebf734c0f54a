"""A calibration sphere on the table read from the spindle at many tool axes: the set-up of ``r_test`` and ``sphere_probe``.

A five-axis machine's rotary axes are measured by keeping a point of the spindle (the R-test's
sensor nest, or the probe ball) on a sphere fixed to the table while the tool axis turns: the
commanded tool poses all put the spindle point ``t`` (tool frame) on the sphere centre ``c`` (base
frame) with the set-up's tool axes,

    p = c - R t,    R e_z = a_k      (R: the smallest rotation taking e_z to a_k; the rotation
                                       about the tool axis is the machine's, not commanded)

and the instrument reads where the sphere centre is relative to that spindle point, in the tool
frame's axes (for a table-table machine: the machine's X Y Z axes):

    d = R^T (c + e_c - p) - (t + e_t)                          (zero on a perfect machine)

with ``p, R`` the tool pose the machine reaches, ``e_c`` the sphere's location error (base frame)
and ``e_t`` the spindle point's (tool frame). Keep ``t`` on the tool axis (``[0, 0, z]``): then
``R t`` does not depend on the rotation about the tool axis and the nominal readings are zero.

Set-up block::

    label: a45_c_turn
    sphere: [0.1, 0.0, 0.03]        # c, the sphere centre, base frame (m or quantities)
    offset: [0, 0, 0]               # t, the nest centre / probe ball centre in the tool frame (default 0)
    tilt: 45 deg                    # the tool axes: at this angle from the base z axis ...
    azimuth: [0 deg, 360 deg]       # ... from the first to the last azimuth (about base z, from x), both ends
    samples: 13
    # axes: [[0, 0, 1], [0.5, 0, 0.866]]   #   or the tool axes (i, j, k) listed

``tilt`` and ``azimuth`` give ``a = (sin τ cos φ, sin τ sin φ, cos τ)``; a table-table A/C machine
whose tool axis is ``(sin A sin C, sin A cos C, cos A)`` has ``A = τ`` and ``C = 90° - φ``, so a
full azimuth turn (0 to 360 deg) is a full C turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from kincal.errors import ConfigError
from kincal.files.yaml_block import BlockReader, key_path
from kincal.model.tool_axis import axis_rotations
from kincal.model.parameters import Parameter
from kincal.plugin.instrument import Instrument, Setup

SPHERE_SETUP_KEYS = ("label", "sphere", "offset", "tilt", "azimuth", "samples", "axes")


@dataclass(frozen=True)
class SphereSetup(Setup):
    """A sphere on the table read at several tool axes.

    Attributes:
        sphere: ``c``, the sphere centre, base frame, m.
        offset: ``t``, the spindle point (nest centre, probe ball centre) in the tool frame, m.
        axes: the unit tool axes of the samples (base frame), one per sample.
    """

    sphere: tuple[float, float, float]
    offset: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], ...]


def parse_sphere_setup(block: dict[str, Any], where: str, keys: tuple[str, ...] = SPHERE_SETUP_KEYS) -> SphereSetup:
    """Read a sphere set-up block (module docstring).

    Raises:
        ConfigError: neither or both of ``axes`` and ``tilt``, an axis of zero length, fewer than one sample.
        UnitError: a quantity of the wrong kind.
    """
    reader = BlockReader(block, where, keys)
    if reader.has("axes") == reader.has("tilt"):
        raise ConfigError("give the tool axes as exactly one of 'axes' (a list of [i, j, k]) or 'tilt' with 'azimuth' and 'samples'", where)
    if reader.has("axes"):
        listed = block["axes"]
        if not isinstance(listed, list) or not listed:
            raise ConfigError(f"expected a non-empty list of tool axes [i, j, k], got {listed!r}", key_path(where, "axes"))
        axes = []
        for i, value in enumerate(listed):
            vector = np.array(BlockReader.vector_of(value, ("ratio",) * 3, key_path(where, f"axes[{i}]")))
            if not np.linalg.norm(vector) > 0.0:
                raise ConfigError("a tool axis of zero length has no direction; expected [i, j, k] not all 0", key_path(where, f"axes[{i}]"))
            axes.append(vector / np.linalg.norm(vector))
    else:
        tilt = reader.quantity("tilt", "angle")
        if not 0.0 <= tilt <= math.pi:
            raise ConfigError(f"a tilt of {math.degrees(tilt):.4g} deg; expected 0 .. 180 deg from the base z axis", key_path(where, "tilt"))
        first, last = reader.vector("azimuth", ("angle", "angle"), default=[0.0, 0.0])
        samples = reader.whole("samples", 1)
        phi = np.linspace(first, last, samples) if samples > 1 else np.array([first])
        axes = list(np.column_stack([math.sin(tilt) * np.cos(phi), math.sin(tilt) * np.sin(phi), np.full(samples, math.cos(tilt))]))
    return SphereSetup(
        label=reader.label(), samples=len(axes), sphere=tuple(reader.vector("sphere")), offset=tuple(reader.vector("offset", default=[0.0, 0.0, 0.0])),
        axes=tuple(tuple(float(x) for x in a) for a in axes),
    )


def sphere_poses(setup: SphereSetup) -> np.ndarray:
    """The commanded tool poses (samples, 4, 4): ``p = c - R t`` with ``R e_z`` the sample's tool axis."""
    poses = np.tile(np.eye(4), (setup.samples, 1, 1))
    poses[:, :3, :3] = axis_rotations(np.array(setup.axes))
    poses[:, :3, 3] = np.asarray(setup.sphere) - poses[:, :3, :3] @ np.asarray(setup.offset)
    return poses


def sphere_offset(setup: SphereSetup, position: ca.SX, rotation: ca.SX, sphere_error: ca.SX, offset_error: ca.SX) -> ca.SX:
    """``d = R^T (c + e_c - p) - (t + e_t)``: the sphere centre from the spindle point, tool-frame axes (3 x 1, m)."""
    return rotation.T @ (ca.DM(setup.sphere) + sphere_error - position) - (ca.DM(setup.offset) + offset_error)


class SphereInstrument(Instrument[SphereSetup]):
    """An instrument reading a sphere on the table from the spindle at many tool axes (``r_test``, ``sphere_probe``).

    It reads the set-up block (:func:`parse_sphere_setup`) and commands the reading point onto the
    sphere centre at each tool axis (:func:`sphere_poses`); a subclass gives its error sources
    (:meth:`length_errors`), equation and noise.
    """

    def parse_setup(self, block: dict[str, Any], where: str) -> SphereSetup:
        return parse_sphere_setup(block, where)

    def trajectory(self, setup: SphereSetup) -> np.ndarray:
        """The reading point (nest or probe ball centre) on the sphere centre at each tool axis (:func:`sphere_poses`)."""
        return sphere_poses(setup)

    @staticmethod
    def length_errors(label: str, entries: list[tuple[str, float, str]]) -> list[Parameter]:
        """Length ES ``label_suffix`` (1-based, in order) from ``(suffix, tolerance m, meaning)`` entries."""
        return [Parameter(f"{label}_{suffix}", i, "length", tolerance, source=label, meaning=meaning)
                for i, (suffix, tolerance, meaning) in enumerate(entries, start=1)]
