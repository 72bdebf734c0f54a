"""C code of the calibrated machine for a controller: CasADi-generated kinematics and a stdin/stdout harness.

A controller's real-time loop runs no Python. :func:`c_sources` turns a compensation into C
source that ``cc -O2 DIR/*.c -lm`` builds, with the identified values baked in as constants:

- ``<tag>_inverse(target, q_start) -> (commands, q, d, step)``: the commands ``kincal compensate``
  writes. Newton on the NC's inverse kinematics ``r(q) = [h(q, e_nc); task(T(q, e_nc)) - target] = 0``,
  a fixed number of steps (:data:`INVERSE_STEPS`) from ``q_start`` (the previous solution in a
  control loop: warm-started, so that two steps reach round-off on a trajectory), each
  ``q <- q - s J^-1 r`` with ``s = min(1, 0.5 / max|J^-1 r|)`` as :meth:`Kinematics.solve_inverse`;
  then strategy C's correction ``d = EIJ_extra(q; e_nc) e_extra`` (:meth:`NcModel.correction_function`),
  the corrected target ``p - d_p``, ``exp(-[d_θ]x) R``, and :data:`CORRECTED_STEPS` more steps to
  it. ``step`` is the larger of the two solves' last Newton steps (m or rad): the caller calls
  again from ``q`` while it is above its tolerance (the harness: :data:`STEP_TOLERANCE`).
- ``<tag>_forward(commands, q_start) -> (task, position, rotation, q, step)``: the calibrated
  machine's forward kinematics, every identified error source in the model: the loop closures
  ``h(u, a; e) = 0`` solved for the passive joints ``u`` by :data:`FORWARD_STEPS` Newton steps from
  ``q_start``, then the tool pose ``T(q; e)``.

Each Newton step is one SX function (the residual, its Jacobian and the linear solve, with common
subexpressions eliminated); the exported functions are MX graphs that call it a fixed number of
times, so the code holds one step, not one per iteration. The harness ``<tag>_main.c`` reads a
target per line on standard input (the machine's task coordinates, whitespace-separated, SI: m,
and rad as rotation-vector components), warm-starts each pose from the previous one (the first
from the machine's home), and writes the commands, one line per pose, ``%.17g``; ``--forward``
reads commands and writes the calibrated machine's task coordinates.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from kincal.compensation.strategies import NcModel
from kincal.model.kinematics import TASK_INDEX, Kinematics, function_tag
from kincal.model.spatial import vee_antisymmetric

C_MARKER = "/* kincal export: C code of the calibrated machine */"
"""The first line of every C file :func:`c_sources` writes (:mod:`kincal.files.output_files`)."""
INVERSE_STEPS = 3
"""Newton steps of the NC's inverse kinematics to the target, per call."""
CORRECTED_STEPS = 2
"""... and to strategy C's corrected target (microns away: one step is at 1e-10, the second at round-off)."""
FORWARD_STEPS = 3
"""Newton steps of the loop closures in the forward kinematics, per call."""
STEP_TOLERANCE = 1e-7
"""The harness calls again while the last Newton step is above this (m or rad). Newton converges
quadratically, ``|error after| <= K |step|^2`` with ``K`` about 2 on the Tsai PKM (strategy C's
70 µm correction: steps of 7e-5 then 1e-8), so after a step of 1e-7 the solution is within about
1e-14 of the root."""
MAX_CALLS = 30
"""The harness gives up on a pose (exit status 1, the line named) after this many calls."""


@dataclass(frozen=True)
class CExport:
    """The generated C sources.

    Attributes:
        files: file name -> text: ``<tag>_kinematics.c``, ``<tag>_kinematics.h``, ``<tag>_main.c``.
        inverse: the CasADi function ``<tag>_inverse`` the code is generated from.
        forward: the CasADi function ``<tag>_forward``.
        tag: the prefix of the file and function names (:func:`kincal.model.kinematics.function_tag`).
    """

    files: dict[str, str]
    inverse: ca.Function
    forward: ca.Function
    tag: str

    @property
    def code_bytes(self) -> int:
        """Size of the generated kinematics (``.c`` and ``.h``, not the harness), bytes."""
        return sum(len(text.encode()) for name, text in self.files.items() if "_kinematics." in name)


def rotation_from_vector(w: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """Rodrigues: ``exp([w]x) = I + a [w]x + b [w]x^2``, ``a = sin θ / θ``, ``b = (1 - cos θ) / θ^2``, ``θ = |w|``.

    Below ``θ^2 = 1e-16`` the series ``a = 1 - θ^2/6``, ``b = 1/2 - θ^2/24`` (exact in double
    precision there); the other branch is evaluated at ``θ = 1``, so no branch divides by zero.
    """
    theta2 = ca.dot(w, w)
    small = theta2 < 1e-16
    theta = ca.sqrt(ca.if_else(small, 1.0, theta2))
    a = ca.if_else(small, 1.0 - theta2 / 6.0, ca.sin(theta) / theta)
    b = ca.if_else(small, 0.5 - theta2 / 24.0, (1.0 - ca.cos(theta)) / (theta * theta))
    k = ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))
    return ca.DM.eye(3) + a * k + b * (k @ k)


def rotation_vector(r: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """``log(R)``, axis · angle, for angles below π: ``θ = atan2(|v|, (tr R - 1)/2)``, ``w = θ v / |v|``, ``[v]x = (R - R^T)/2``."""
    v = vee_antisymmetric(r)
    s2 = ca.dot(v, v)
    small = s2 < 1e-24
    s = ca.sqrt(ca.if_else(small, 1.0, s2))
    theta = ca.atan2(s, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0)
    return ca.if_else(small, 1.0, theta / s) * v


def _limited(q: ca.SX, delta: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``q + s delta`` with ``s = min(1, 0.5 / max|delta|)`` (at most 0.5 m or rad per step), and the step's size."""
    largest = ca.mmax(ca.fabs(delta))
    scale = ca.fmin(1.0, 0.5 / ca.fmax(largest, 1e-300))
    return q + scale * delta, scale * largest


def inverse_step(kinematics: Kinematics, e: np.ndarray, name: str) -> ca.Function:
    """One Newton step of the inverse kinematics of the model ``e``: ``(q, target_rotation, target_position) -> (q, step)``."""
    k = kinematics
    target_r, target_p = ca.SX.sym("target_rotation", 3, 3), ca.SX.sym("target_position", 3)
    r, p = k.tool_expression
    full = ca.vertcat(p - target_p, vee_antisymmetric(r @ target_r.T))
    residual = ca.vertcat(k.closure_expression, *[full[TASK_INDEX[c]] for c in k.machine.task])
    residual = ca.substitute(residual, k.e, ca.DM(e))
    q_next, size = _limited(k.q, -ca.solve(ca.jacobian(residual, k.q), residual))
    return ca.Function(name, [k.q, target_r, target_p], [q_next, size], ["q", "target_rotation", "target_position"], ["q_next", "step"], {"cse": True})


def forward_step(kinematics: Kinematics, e: np.ndarray, name: str) -> ca.Function:
    """One Newton step of the loop closures of the model ``e`` on the passive joints: ``q -> (q, step)``."""
    k = kinematics
    passive = [k.q[int(i)] for i in k.passive_index]
    h = ca.substitute(k.closure_expression, k.e, ca.DM(e))
    u = ca.vertcat(*passive)
    u_next, size = _limited(u, -ca.solve(ca.jacobian(h, u), h))
    q_next = ca.SX(k.q)
    for j, i in enumerate(k.passive_index):
        q_next[int(i)] = u_next[j]
    return ca.Function(name, [k.q], [q_next, size], ["q"], ["q_next", "step"], {"cse": True})


def _task_targets(kinematics: Kinematics, target: ca.MX) -> tuple[ca.MX, ca.MX]:
    """The target rotation and position of the machine's task coordinates (the others 0, as :func:`poses_from_task`)."""
    full = [ca.MX(0.0)] * 6
    for j, c in enumerate(kinematics.machine.task):
        full[TASK_INDEX[c]] = target[j]
    return rotation_from_vector(ca.vertcat(*full[3:])), ca.vertcat(*full[:3])


def inverse_function(nc: NcModel, inverse_steps: int = INVERSE_STEPS, corrected_steps: int = CORRECTED_STEPS) -> ca.Function:
    """``<tag>_inverse(target, q_start) -> (commands, q, d, step)``: the compensated NC's commands (see the module docstring)."""
    k = nc.kinematics
    tag = function_tag(k.machine.name)
    step = inverse_step(k, nc.compensation.nc_values, f"{tag}_inverse_step")
    target, start = ca.MX.sym("target", len(k.machine.task)), ca.MX.sym("q_start", k.n_q)
    rotation, position = _task_targets(k, target)
    q, size = start, ca.MX(0.0)
    for _ in range(inverse_steps):
        q, size = step(q, rotation, position)
    d = ca.MX.zeros(6, 1)
    if nc.compensation.extra:
        d = nc.correction_function()(q)
        rotation, position = rotation_from_vector(-d[3:]) @ rotation, position - d[:3]
        nominal = size  # d is only as good as the q it is evaluated at: both solves must have converged
        for _ in range(corrected_steps):
            q, size = step(q, rotation, position)
        size = ca.fmax(nominal, size)
    commands = ca.vertcat(*[q[int(i)] for i in k.actuated_index])
    return ca.Function(f"{tag}_inverse", [target, start], [commands, q, d, size], ["target", "q_start"], ["commands", "q", "d", "step"])


def forward_function(kinematics: Kinematics, e: np.ndarray, steps: int = FORWARD_STEPS) -> ca.Function:
    """``<tag>_forward(commands, q_start) -> (task, position, rotation, q, step)``: the model ``e``'s tool pose for the commands."""
    k = kinematics
    tag = function_tag(k.machine.name)
    commands, start = ca.MX.sym("commands", len(k.actuated_index)), ca.MX.sym("q_start", k.n_q)
    parts = [start[i] for i in range(k.n_q)]
    for j, i in enumerate(k.actuated_index):
        parts[int(i)] = commands[j]
    q, size = ca.vertcat(*parts), ca.MX(0.0)
    if k.n_h:
        step = forward_step(k, e, f"{tag}_forward_step")
        for _ in range(steps):
            q, size = step(q)
    r, p = k.tool_expression
    tool = ca.Function(f"{tag}_tool", [k.q], [ca.substitute(r, k.e, ca.DM(e)), ca.substitute(p, k.e, ca.DM(e))], {"cse": True})
    rotation, position = tool(q)
    full = ca.vertcat(position, rotation_vector(rotation))
    task = ca.vertcat(*[full[TASK_INDEX[c]] for c in k.machine.task])
    return ca.Function(
        f"{tag}_forward", [commands, start], [task, position, rotation, q, size],
        ["commands", "q_start"], ["task", "position", "rotation", "q", "step"],
    )


def _generated(functions: list[ca.Function], name: str) -> tuple[str, str]:
    """CasADi's C source and header of ``functions`` (``name.c``, ``name.h``)."""
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    for function in functions:
        generator.add(function)
    with tempfile.TemporaryDirectory() as folder:
        generator.generate(f"{folder}/")
        return (Path(folder) / f"{name}.c").read_text(), (Path(folder) / f"{name}.h").read_text()


def _c_array(values: np.ndarray) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def c_sources(nc: NcModel, e_calibrated: np.ndarray, description: str = "") -> CExport:
    """The C sources of the compensated inverse kinematics of ``nc`` and the forward kinematics of ``e_calibrated``.

    Args:
        nc: the compensated NC (its parameters and, for strategy C, the extra ES are baked in).
        e_calibrated: (n_e,) the identified machine errors, SI, for the forward kinematics.
        description: a line for the files' header comment (the experiment, the strategy).
    """
    k = nc.kinematics
    machine = k.machine
    tag = function_tag(machine.name)
    inverse = inverse_function(nc)
    forward = forward_function(k, np.asarray(e_calibrated, dtype=float))
    name = f"{tag}_kinematics"
    source, header = _generated([inverse, forward], name)
    comment = (
        f"/* machine: {machine.name}; {description}\n"
        f" * {tag}_inverse(target[{len(machine.task)}], q_start[{k.n_q}]) -> commands[{len(k.actuated_index)}], q[{k.n_q}], d[6], step[1]\n"
        f" * {tag}_forward(commands[{len(k.actuated_index)}], q_start[{k.n_q}]) -> task[{len(machine.task)}], position[3], rotation[3x3, column-major], q[{k.n_q}], step[1]\n"
        f" * task: {', '.join(machine.task)} (m, rad: rotation-vector components); commands: {', '.join(machine.actuated)} "
        f"(m or rad); q: {', '.join(machine.moving_joints)}. SI units. */\n"
    )
    files = {
        f"{name}.c": f"{C_MARKER}\n{comment}{source}",
        f"{name}.h": f"{C_MARKER}\n{comment}{header}",
        f"{tag}_main.c": f"{C_MARKER}\n{comment}{_harness(k, tag, inverse, forward)}",
    }
    return CExport(files, inverse, forward, tag)


def _harness(k: Kinematics, tag: str, inverse: ca.Function, forward: ca.Function) -> str:
    """The ``main`` that reads targets (or commands) from standard input and writes commands (or task coordinates)."""
    n_task, n_a = len(k.machine.task), len(k.actuated_index)
    sizes = {f: (max(f.sz_arg(), 1), max(f.sz_res(), 1), max(f.sz_iw(), 1), max(f.sz_w(), 1)) for f in (inverse, forward)}
    (ia, ir, ii, iw), (fa, fr, fi, fw) = sizes[inverse], sizes[forward]
    return f"""\
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{tag}_kinematics.h"

/* The harness: one target per line on stdin, the commands on stdout (see the usage below). */
#define N_TASK {n_task}
#define N_A {n_a}
#define N_Q {k.n_q}
#define STEP_TOLERANCE {STEP_TOLERANCE!r}
#define MAX_CALLS {MAX_CALLS}

static const double HOME[N_Q] = {_c_array(k.machine.home_configuration())};

/* work space of the generated functions: static, no allocation in the loop */
static const casadi_real *inverse_arg[{ia}];
static casadi_real *inverse_res[{ir}];
static casadi_int inverse_iw[{ii}];
static casadi_real inverse_w[{iw}];
static const casadi_real *forward_arg[{fa}];
static casadi_real *forward_res[{fr}];
static casadi_int forward_iw[{fi}];
static casadi_real forward_w[{fw}];

/* Newton from q (updated) by calls of the generated function until its last step is below the tolerance; 0 when converged */
static int inverse_from(const double *target, double *q, double *commands, double *d) {{
    double start[N_Q], step;
    for (int call = 0; call < MAX_CALLS; call++) {{
        memcpy(start, q, sizeof start);
        inverse_arg[0] = target;
        inverse_arg[1] = start;
        inverse_res[0] = commands;
        inverse_res[1] = q;
        inverse_res[2] = d;
        inverse_res[3] = &step;
        if ({tag}_inverse(inverse_arg, inverse_res, inverse_iw, inverse_w, 0) || !isfinite(step)) return -1;
        if (step <= STEP_TOLERANCE) return 0;
    }}
    return -1;
}}

static int forward_from(const double *commands, double *q, double *task) {{
    double start[N_Q], position[3], rotation[9], step;
    for (int call = 0; call < MAX_CALLS; call++) {{
        memcpy(start, q, sizeof start);
        forward_arg[0] = commands;
        forward_arg[1] = start;
        forward_res[0] = task;
        forward_res[1] = position;
        forward_res[2] = rotation;
        forward_res[3] = q;
        forward_res[4] = &step;
        if ({tag}_forward(forward_arg, forward_res, forward_iw, forward_w, 0) || !isfinite(step)) return -1;
        if (step <= STEP_TOLERANCE) return 0;
    }}
    return -1;
}}

/* one pose: warm-started from the previous solution q, else (a far jump) from the home as kincal does; q keeps the last solution */
static int solve(int forward, const double *in, double *q, double *out, double *d) {{
    double warm[N_Q];
    memcpy(warm, q, sizeof warm);
    if (!(forward ? forward_from(in, q, out) : inverse_from(in, q, out, d))) return 0;
    memcpy(q, HOME, sizeof warm);
    if (!(forward ? forward_from(in, q, out) : inverse_from(in, q, out, d))) return 0;
    memcpy(q, warm, sizeof warm);
    return -1;
}}

/* the numbers of a line: count of them, or -1 if a field is not a finite number */
static int read_numbers(char *line, double *values, int most) {{
    int count = 0;
    char *cursor = line, *end;
    for (;;) {{
        while (*cursor == ' ' || *cursor == '\\t' || *cursor == ',' || *cursor == '\\r' || *cursor == '\\n') cursor++;
        if (!*cursor || *cursor == '#') return count;
        errno = 0;
        double value = strtod(cursor, &end);
        if (end == cursor || errno == ERANGE || !isfinite(value)) return -1;
        if (count < most) values[count] = value;
        count++;
        cursor = end;
    }}
}}

int main(int argc, char **argv) {{
    int forward = argc == 2 && strcmp(argv[1], "--forward") == 0;
    if (argc > 2 || (argc == 2 && !forward)) {{
        fprintf(stderr, "usage: %s [--forward] < INPUT\\n"
                "  reads one target per line: {' '.join(k.machine.task)} (m, rad), whitespace-separated; writes the commands "
                "{' '.join(k.machine.actuated)} (m or rad), one line per target\\n"
                "  --forward: reads commands, writes the calibrated machine's task coordinates\\n", argv[0]);
        return 2;
    }}
    double q[N_Q], in[N_Q + N_TASK + 1], out[N_Q + N_TASK], d[6];
    int expected = forward ? N_A : N_TASK, width = forward ? N_TASK : N_A;
    char line[4096];
    long number = 0;
    memcpy(q, HOME, sizeof q);
    while (fgets(line, sizeof line, stdin)) {{
        number++;
        int count = read_numbers(line, in, N_Q + N_TASK + 1);
        if (count == 0) continue;
        if (count != expected) {{
            fprintf(stderr, "kincal export: error: stdin:%ld: expected %d numbers (%s), got %s\\n", number, expected,
                    forward ? "{' '.join(k.machine.actuated)}" : "{' '.join(k.machine.task)}", count < 0 ? "a field that is not a finite number" : "another count");
            return 2;
        }}
        if (solve(forward, in, q, out, d)) {{
            fprintf(stderr, "kincal export: error: stdin:%ld: %s kinematics did not converge (unreachable?)\\n", number, forward ? "forward" : "inverse");
            return 1;
        }}
        for (int i = 0; i < width; i++) printf(i ? " %.17g" : "%.17g", out[i]);
        printf("\\n");
    }}
    return 0;
}}
"""
