"""A rotary delta's calibration in Klipper's ``rotary_delta`` kinematics: its own model fitted to kincal's calibrated machine.

Klipper's rotary delta (``[printer] kinematics: rotary_delta``) puts the shoulder of arm ``i`` at
``shoulder_radius`` from the centre at the azimuth ``angle_i``, ``shoulder_height`` above the bed;
at stepper angle ``s_i`` (rad, positive raising the arm) the elbow is at

    E_i = ((u_i cos s_i + R) cos α_i, (u_i cos s_i + R) sin α_i, u_i sin s_i + H)

and the toolhead ``P`` is where the three spheres ``|P - E_i| = l_i`` meet, below the elbows
(``R`` and ``H`` already net of the effector's radius and the toolhead's height). After homing the
stepper angle is ``s_i = s_E,i - (θ_i - θ_E)`` with ``θ`` kincal's motor angle (positive down) and
``θ_E`` the motor angle at which the endstop triggers; ``s_E,i`` is the angle Klipper derives from
``position_endstop_i``: the toolhead height at ``x = y = 0`` at which arm ``i`` is at it.

:func:`fit_rotary_delta` fits ``R, H, α_i, u_i, l_i`` and the per-arm offset ``c_i`` of
``s_i = c_i - θ_i`` to the calibrated machine's forward kinematics over a grid of the workspace
(nonlinear least squares on the tool positions), and reports what the model leaves: the errors
Klipper cannot describe (a tilted motor axis, a parallelogram that is not one). Klipper's ``z = 0``
is put at the bottom face of the workspace box. The linear deltas of ``[printer] kinematics:
delta``, RepRapFirmware and Marlin (``M665``/``M666``) cannot describe a rotary delta at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from kincal.errors import CompensationError
from kincal.model.kinematics import Kinematics
from kincal.model.task_poses import poses_from_task

KLIPPER_MARKER = "# kincal export: Klipper rotary_delta calibration"


@dataclass(frozen=True)
class RotaryDelta:
    """Klipper's rotary delta parameters (SI: m, rad) fitted to a calibrated machine, with the residual.

    Attributes:
        shoulder_radius, shoulder_height: ``R``, ``H`` (m; ``H`` above Klipper's bed, the workspace's bottom face).
        angles, upper_arms, lower_arms: per arm (rad, m, m), in the order of the machine's actuated joints.
        offsets: ``c_i`` of ``s_i = c_i - θ_i`` (rad).
        bed: kincal's z (m) of Klipper's ``z = 0``.
        residual_rms, residual_max: the model's tool position error against the calibrated machine over the fit grid (m).
    """

    shoulder_radius: float
    shoulder_height: float
    angles: np.ndarray
    upper_arms: np.ndarray
    lower_arms: np.ndarray
    offsets: np.ndarray
    bed: float
    residual_rms: float
    residual_max: float

    def toolhead(self, motor_angles: np.ndarray) -> np.ndarray:
        """Klipper's toolhead position (N, 3) in kincal's base frame for kincal's motor angles (N, 3)."""
        return rotary_delta_toolhead(self._vector(), np.atleast_2d(motor_angles)) + [0.0, 0.0, self.bed]

    def position_endstops(self, endstop_angle: float) -> np.ndarray:
        """``position_endstop_i`` (m above the bed) for endstops that trigger at kincal's motor angle ``endstop_angle`` (rad)."""
        s = self.offsets - endstop_angle
        reach = self.upper_arms * np.cos(s) + self.shoulder_radius
        return self.upper_arms * np.sin(s) + self.shoulder_height - np.sqrt(self.lower_arms**2 - reach**2)

    def _vector(self) -> np.ndarray:
        return np.concatenate([[self.shoulder_radius, self.shoulder_height], self.angles, self.upper_arms, self.lower_arms, self.offsets])


def rotary_delta_toolhead(p: np.ndarray, motor_angles: np.ndarray) -> np.ndarray:
    """The toolhead (N, 3) above Klipper's bed of parameters ``p = (R, H, α[3], u[3], l[3], c[3])`` at motor angles (N, 3)."""
    radius, height, alpha, upper, lower, offset = p[0], p[1], p[2:5], p[5:8], p[8:11], p[11:14]
    s = offset - motor_angles
    reach = upper * np.cos(s) + radius
    elbows = np.stack([reach * np.cos(alpha), reach * np.sin(alpha), upper * np.sin(s) + height], axis=-1)  # (N, 3 arms, 3)
    return _trilateration(elbows, lower**2)


def _trilateration(centres: np.ndarray, radius2: np.ndarray) -> np.ndarray:
    """The point (N, 3) at squared distances ``radius2`` (3,) from three centres (N, 3, 3), the one below their plane."""
    a, b, c = centres[:, 0], centres[:, 1], centres[:, 2]
    ex = b - a
    d = np.linalg.norm(ex, axis=1)
    ex /= d[:, None]
    i = np.einsum("nj,nj->n", ex, c - a)
    ey = c - a - i[:, None] * ex
    j = np.linalg.norm(ey, axis=1)
    ey /= j[:, None]
    ez = np.cross(ex, ey)
    x = (radius2[0] - radius2[1] + d**2) / (2 * d)
    y = (radius2[0] - radius2[2] + i**2 + j**2 - 2 * i * x) / (2 * j)
    z = np.sqrt(np.maximum(radius2[0] - x**2 - y**2, 0.0))
    point = a + x[:, None] * ex + y[:, None] * ey
    return point - np.sign(ez[:, 2:3]) * z[:, None] * ez  # below the elbows


def _start(kinematics: Kinematics, bed: float) -> np.ndarray:
    """Start values from the nominal geometry: each motor's axis point, its elbow (the next joint's frame), the home."""
    machine = kinematics.machine
    home = machine.home_configuration()
    children = {j.parent: j for j in machine.joints}
    points = []
    for name in machine.actuated:
        joint = machine.joint(name)
        elbow = children.get(joint.child)
        if elbow is None:
            raise CompensationError(f"joint '{name}' carries nothing: not a rotary delta's motor")
        for link in (joint.child, elbow.child):
            p = ca.Function("p", [kinematics.q, kinematics.e], [kinematics.frame_poses[link][1]])(home, np.zeros(kinematics.n_e))
            points.append(np.array(p).ravel())
    points = np.array(points).reshape(3, 2, 3)
    motor, elbow = points[:, 0], points[:, 1]
    alpha = np.arctan2(motor[:, 1], motor[:, 0])
    r_motor = np.hypot(motor[:, 0], motor[:, 1])
    r_elbow = np.einsum("nj,nj->n", elbow[:, :2], np.stack([np.cos(alpha), np.sin(alpha)], axis=1))
    upper = np.hypot(r_elbow - r_motor, elbow[:, 2] - motor[:, 2])
    s_home = np.arctan2(elbow[:, 2] - motor[:, 2], r_elbow - r_motor)
    tool = kinematics.tool_pose(home[None])[0, :3, 3]
    lower = np.linalg.norm(elbow - tool, axis=1)
    theta = home[kinematics.actuated_index]
    return np.concatenate([[float(np.mean(r_motor)), float(np.mean(motor[:, 2])) - bed], alpha, upper, lower, s_home + theta])


def fit_rotary_delta(kinematics: Kinematics, e: np.ndarray, shape: int = 7) -> RotaryDelta:
    """Klipper's rotary delta fitted to the model ``e`` (the calibrated machine) over a ``shape``^3 grid of the workspace.

    Raises:
        CompensationError: not a three-motor parallel machine with revolute motors and task x, y, z, or
            the fit does not describe it (the model is then not a rotary delta's).
    """
    from scipy.optimize import least_squares

    machine = kinematics.machine
    if (len(machine.actuated) != 3 or not machine.loops or sorted(machine.task) != ["x", "y", "z"] or machine.workspace is None
            or any(machine.joint(n).type != "revolute" for n in machine.actuated)):
        raise CompensationError(
            f"Klipper's rotary_delta is a delta with three revolute motors (task x, y, z, a workspace box); machine '{machine.name}' is not one"
        )
    low = machine.workspace.center - machine.workspace.size / 2
    high = machine.workspace.center + machine.workspace.size / 2
    bed = float(low[2])
    axes = [np.linspace(lo, hi, shape) for lo, hi in zip(low, high)]
    targets = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    q = kinematics.solve_inverse(poses_from_task(machine.task, targets), e)
    theta = q[:, kinematics.actuated_index]
    reached = kinematics.tool_pose(q, e)[:, :3, 3] - [0.0, 0.0, bed]

    def residual(p: np.ndarray) -> np.ndarray:
        return (rotary_delta_toolhead(p, theta) - reached).ravel()

    fit = least_squares(residual, _start(kinematics, bed), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=20000)
    error = np.linalg.norm(fit.fun.reshape(-1, 3), axis=1)
    if not np.isfinite(error).all() or error.max() > 1e-3:
        raise CompensationError(
            f"Klipper's rotary_delta model does not describe machine '{machine.name}' (its best fit misses the calibrated "
            f"machine by {error.max() * 1e6:.0f} µm); use --format c"
        )
    p = fit.x
    return RotaryDelta(float(p[0]), float(p[1]), p[2:5], p[5:8], p[8:11], p[11:14], bed, float(np.sqrt(np.mean(error**2))), float(error.max()))


def klipper_text(delta: RotaryDelta, steppers: tuple[str, ...], endstop_angle: float, description: str = "") -> str:
    """The ``[printer]`` and ``[stepper_a/b/c]`` values of Klipper's rotary_delta (mm, degrees), to paste into printer.cfg."""
    endstops = delta.position_endstops(endstop_angle)
    lines = [KLIPPER_MARKER, *([f"# {description}"] if description else []),
             f"# the model leaves {delta.residual_rms * 1e6:.2f} µm rms, {delta.residual_max * 1e6:.2f} µm at most of the calibrated "
             "machine's tool position over the workspace (what Klipper cannot describe)",
             f"# z = 0 is kincal's z = {delta.bed:.6g} m (the workspace's bottom face); endstops trigger at motor angle "
             f"{np.degrees(endstop_angle):.6g} deg (kincal's, positive down)",
             "[printer]", "kinematics: rotary_delta",
             f"shoulder_radius: {delta.shoulder_radius * 1e3:.6f}", f"shoulder_height: {delta.shoulder_height * 1e3:.6f}"]
    for k, (letter, name) in enumerate(zip("abc", steppers)):
        lines += ["", f"[stepper_{letter}]   # {name}", f"angle: {np.degrees(delta.angles[k]) % 360.0:.6f}",
                  f"upper_arm_length: {delta.upper_arms[k] * 1e3:.6f}", f"lower_arm_length: {delta.lower_arms[k] * 1e3:.6f}",
                  f"position_endstop: {endstops[k] * 1e3:.6f}"]
    return "\n".join(lines) + "\n"
