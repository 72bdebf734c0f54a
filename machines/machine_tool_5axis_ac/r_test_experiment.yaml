# The five-axis machine's rotary axes measured with an R-test (ISO 230-7's method; units: SI unless
# a unit is written). See README.md for what it identifies and why.
kincal_experiment: 1
machine: machine_tool_5axis_ac
description: >-
  The eight ISO 230-7 location errors of A and C and the squareness of Y to X injected into the
  true machine. An R-test (three sensors, 0.5 µm) reads a sphere on a
  60 mm stem 100 mm off the C axis: A at 30, 60 and 90 deg, each with a full C turn (13 samples, C 0 to
  360 deg: the first and last command the same pose), and A = 0 once (the singularity: C kept).
  The sphere and the nest have one set of errors (errors: shared). Exact EIJ, noise-free.
instruments:
  - label: rt
    type: r_test
    errors: shared
    setups:
      - {label: a0, sphere: [0.1, 0.0, 0.06], tilt: 0 deg, samples: 1}
      - {label: a30, sphere: [0.1, 0.0, 0.06], tilt: 30 deg, azimuth: [90 deg, -270 deg], samples: 13}
      - {label: a60, sphere: [0.1, 0.0, 0.06], tilt: 60 deg, azimuth: [90 deg, -270 deg], samples: 13}
      - {label: a90, sphere: [0.1, 0.0, 0.06], tilt: 90 deg, azimuth: [90 deg, -270 deg], samples: 13}
eij:
  method: exact
pruning:
  observability_ratio: 0.01
# kept when a cluster is reduced: the location errors (an A zero offset is a C tilt about X, EA0A ~ EA0C, and the
# nest's place in the spindle a translation of the rotary axes, ~ EX0C, EY0A, EZ0A), and the sphere's place on the
# table rather than what only moves the workpiece frame (the C zero offset EC0C, the A-C offset along C)
preferred: [ex0c, ey0c, ea0c, eb0c, ey0a, ez0a, eb0a, ec0a, ec0y, eb0z, ea0z, rt_sphere_x, rt_sphere_y, rt_sphere_z]
solver:
  method: nonlinear
simulation:
  true_errors:
    ex0c: 12 um
    ey0c: -8 um
    ea0c: 20 urad
    eb0c: -15 urad
    ey0a: 10 um
    ez0a: -14 um
    eb0a: 18 urad
    ec0a: -22 urad
    ec0y: 25 urad
  noise: none
  seed: 1
