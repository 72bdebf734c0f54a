# Calibration of the 3-axis machine tool's 21 ISO 230-1 error motions with a laser interferometer
# and a laser tracker (units: SI unless a unit is written). See README.md for why both.
kincal_experiment: 1
machine: machine_tool_3axis
description: >-
  Four error motions injected into the true machine (a lead error of X, a quadratic straightness
  of Y, a pitch of Z, the squareness of Y to X). Laser interferometer: 9 lines (the three axes
  through the middle of the workspace, each again at two other Abbe offsets, and with offset
  reflectors), 11 targets each, each line with its own beam alignment, datum and wavelength
  compensation. Laser tracker: a 5 x 4 x 3 grid of the workspace measured twice, with the
  reflector on the tool point and 120 mm beside it. Exact EIJ, noise-free.
instruments:
  - label: li
    type: laser_interferometer
    errors: per_setup         # every line is re-aligned and re-zeroed: its own tilts, zero and scale
    setups:
      # along X: through the middle, then low and near, high and far (Abbe offsets in Y and Z)
      - {label: X_mid,  start: [0.05, 0.40, 0.25], direction: [1, 0, 0], length: 0.9, samples: 11}
      - {label: X_low,  start: [0.05, 0.05, 0.05], direction: [1, 0, 0], length: 0.9, samples: 11}
      - {label: X_high, start: [0.05, 0.75, 0.45], direction: [1, 0, 0], length: 0.9, samples: 11, target: [0, 0.10, 0]}
      # along Y
      - {label: Y_mid,  start: [0.50, 0.05, 0.25], direction: [0, 1, 0], length: 0.7, samples: 11}
      - {label: Y_low,  start: [0.15, 0.05, 0.05], direction: [0, 1, 0], length: 0.7, samples: 11, target: [0.10, 0, 0]}
      - {label: Y_high, start: [0.95, 0.05, 0.45], direction: [0, 1, 0], length: 0.7, samples: 11}
      # along Z (reflector offset from the spindle axis, so that the ram's tilts show)
      - {label: Z_mid,  start: [0.50, 0.40, 0.05], direction: [0, 0, 1], length: 0.4, samples: 11}
      - {label: Z_a,    start: [0.15, 0.05, 0.05], direction: [0, 0, 1], length: 0.4, samples: 11, target: [0.10, 0, 0]}
      - {label: Z_b,    start: [0.95, 0.75, 0.05], direction: [0, 0, 1], length: 0.4, samples: 11, target: [0, 0.10, 0]}
  - label: lt
    type: laser_tracker
    errors: per_setup         # the reflector moves to another nest: each run its own registration
    setups:
      - label: tool_point
        tracker_position: [1.8, -1.2, 0.6]
        reflector: [0, 0, 0]
        grid: {center: [0.5, 0.4, 0.25], size: [0.9, 0.7, 0.4], shape: [5, 4, 3]}
      - label: offset
        tracker_position: [1.8, -1.2, 0.6]
        reflector: [0.12, 0.12, -0.05]
        grid: {center: [0.5, 0.4, 0.25], size: [0.9, 0.7, 0.4], shape: [5, 4, 3]}
eij:
  method: exact
pruning:
  observability_ratio: 0.01
preferred: [exx_c1, exy_c2, ebz_c1, ec0y]
solver:
  method: nonlinear
simulation:
  true_errors:
    exx_c1: 2.0e-5            # X lead error: 20 µm/m
    exy_c2: 3.0e-5            # Y straightness in X, quadratic: 30 µm/m² (19 µm at Y = 0.8 m)
    ebz_c1: 5.0e-5            # Z pitch about Y: 50 µrad/m (25 µrad over the Z travel)
    ec0y: 40 urad             # squareness of Y to X
  noise: none
  seed: 1
