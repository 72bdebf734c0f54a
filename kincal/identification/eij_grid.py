"""The EIJ interpolated on a grid of task coordinates, as the paper does.

The exact EIJ is computed at the nodes of a regular grid spanning the workspace (the paper:
252 nodes over 380 x 380 x 760 mm), and each of its ``6 x n_e`` coefficients is interpolated
at the measurement poses by ``linear``, ``cubic`` or ``spline`` (quintic) tensor-product
interpolation (scipy's ``RegularGridInterpolator``). The interpolation error is measured
against the exact EIJ on control poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kincal.errors import ConfigError
from kincal.model.kinematics import Kinematics
from kincal.model.task_poses import poses_from_task

METHODS = {"linear": "linear", "cubic": "cubic", "spline": "quintic"}
MINIMUM_NODES = {"linear": 2, "cubic": 4, "spline": 6}


@dataclass(frozen=True)
class InterpolationError:
    """Exact vs interpolated EIJ on control poses.

    Attributes:
        max_abs: largest absolute coefficient error (SI: m/m, m/rad, rad/m, rad/rad).
        max_relative: ``max_abs`` over the largest coefficient of the exact EIJ.
        control_poses: how many poses were compared.
    """

    max_abs: float
    max_relative: float
    control_poses: int


class EijGrid:
    """The EIJ of the nominal machine tabulated on a grid of its task coordinates.

    Args:
        kinematics: the machine's kinematics (the machine must have a workspace box).
        shape: nodes per task coordinate (e.g. ``(6, 6, 7)`` = 252 nodes).
        method: ``linear``, ``cubic`` or ``spline``.
        where: key path for error messages.
    """

    def __init__(self, kinematics: Kinematics, shape: tuple[int, ...], method: str = "cubic", where: str = "eij") -> None:
        machine = kinematics.machine
        if method not in METHODS:
            raise ConfigError(f"unknown interpolation {method!r}; accepted: {', '.join(METHODS)}", f"{where}.interpolation")
        if machine.workspace is None:
            raise ConfigError(f"machine '{machine.name}' has no workspace box to lay a grid on; use 'eij: exact'", where)
        if len(shape) != len(machine.task) or any(n < MINIMUM_NODES[method] for n in shape):
            raise ConfigError(
                f"grid shape {list(shape)} must have {len(machine.task)} entries of at least {MINIMUM_NODES[method]} "
                f"nodes for {method} interpolation", f"{where}.shape",
            )
        self.kinematics = kinematics
        self.method = method
        low = machine.workspace.center - machine.workspace.size / 2
        high = machine.workspace.center + machine.workspace.size / 2
        self.axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(low, high, shape)]
        nodes = np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1).reshape(-1, len(shape))
        q = kinematics.solve_inverse(poses_from_task(machine.task, nodes))
        values = kinematics.eij(q).reshape(*shape, 6 * kinematics.n_e)
        self.node_count = len(nodes)
        from scipy.interpolate import RegularGridInterpolator  # heavy (about 0.5 s): only an experiment with 'eij: grid' needs it

        self._interpolator = RegularGridInterpolator(self.axes, values, method=METHODS[method])

    def __call__(self, configurations: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """The interpolated EIJ (N, 6, n_e) at commanded tool poses (N, 4, 4); configurations are unused."""
        coordinates = self.kinematics.task_coordinates(poses)
        return self._interpolator(coordinates).reshape(len(poses), 6, self.kinematics.n_e)

    def error(self, poses: np.ndarray) -> InterpolationError:
        """Compare with the exact EIJ at ``poses`` (N, 4, 4)."""
        q = self.kinematics.solve_inverse(poses)
        exact = self.kinematics.eij(q)
        difference = np.abs(self(q, poses) - exact).max()
        return InterpolationError(float(difference), float(difference / np.abs(exact).max()), len(poses))
