"""The serial benchmarks' simulated robot: the bundled arm6r (UR5 geometry) with realistic errors, seen by a laser tracker.

One set-up for ``bench_serial.py``, ``bench_startup.py`` and ``bench_scale.py`` (the same as
``tests/test_serial_calibration.py``'s): 0.1-1 mm / 0.1-1 mrad of error, random sign, on every
component of every moving joint's origin and on its offset; a tracker 2.7 m from the base and
turned by 2 rad, ``INSTRUMENT = Trans(2.5, -1.0, 0.4) · Rx(0.3) Ry(-0.2) Rz(2.0)`` (base in
tracker coordinates); a target ``TARGET`` 0.13 m off the flange; 15 µm of noise per coordinate.
The "real" arm is the full nonlinear model with those errors (:meth:`Kinematics.tool_pose`).
SI throughout (m, rad).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
ARM = REPO / "machines" / "arm6r" / "arm6r.urdf"
TIP = "tool0"
NOISE = 15e-6
"""Tracker noise per coordinate (m)."""
TARGET = np.array([0.02, -0.03, 0.12])
"""The target on the flange (``tool0``), m."""


def instrument_pose() -> np.ndarray:
    """``INSTRUMENT`` of the module docstring (4, 4): the arm's base in the tracker's frame."""
    from scipy.spatial.transform import Rotation

    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("XYZ", [0.3, -0.2, 2.0]).as_matrix()
    pose[:3, 3] = [2.5, -1.0, 0.4]
    return pose


def realistic_errors(machine, seed: int = 1) -> np.ndarray:
    """The true error vector: ``± U(0.1, 1) · 10⁻³`` (m or rad) on every error term of a moving joint, 0 on fixed joints."""
    rng = np.random.default_rng(seed)
    errors = np.zeros(len(machine.parameters))
    for term in machine.error_terms:
        if machine.joint(term.joint).type != "fixed":
            errors[term.parameter] = rng.uniform(0.1, 1.0) * rng.choice([-1.0, 1.0]) * 1e-3
    return errors


def random_configurations(machine, count: int, seed: int) -> np.ndarray:
    """Joint values (count, n) uniform within the URDF limits (±π when unlimited)."""
    limits = np.array([machine.joint(n).limits or (-np.pi, np.pi) for n in machine.actuated])
    return limits[:, 0] + (limits[:, 1] - limits[:, 0]) * np.random.default_rng(seed).random((count, len(limits)))


def tracker_positions(kinematics, q: np.ndarray, errors: np.ndarray, noise_seed: int | None = None) -> np.ndarray:
    """The target in the tracker's frame (N, 3) on the arm with ``errors``; plus ``NOISE`` (normal, seeded) unless ``noise_seed`` is None."""
    seen = (instrument_pose() @ kinematics.tool_pose(q, errors) @ np.r_[TARGET, 1.0])[:, :3]
    if noise_seed is None:
        return seen
    return seen + NOISE * np.random.default_rng(noise_seed).standard_normal(seen.shape)


def write_postures(path: Path, names, q: np.ndarray, positions: np.ndarray, title: str = "simulated") -> Path:
    """kincal's joint + measurement CSV (``names..., x, y, z``; m, rad), written in bulk with every digit."""
    with open(path, "w") as out:
        out.write(f"# {title}: m, rad\n" + ",".join([*names, "x", "y", "z"]) + "\n")
        np.savetxt(out, np.hstack([q, positions]), delimiter=",", fmt="%.17g")
    return Path(path)
