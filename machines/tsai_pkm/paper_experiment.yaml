# The calibration test case of the paper, section 4 (units: SI unless a unit is written).
kincal_experiment: 1
machine: tsai_pkm
description: >-
  Four errors injected into the true machine (paper Table 2), three ball-bar circles of 150 mm
  radius joining three table points to three tool points, 51 samples each (153 readings),
  43 ES (36 machine + 7 ball bar), EIJ interpolated on a 252-node grid (cubic), pruning at 1/100.
instruments:
  - label: bb
    type: ballbar
    errors: shared            # the paper's 7 ball-bar ES, common to the three set-ups
    setups:
      - {label: A, table_ball: [0.0, 0.0, -0.9], tool_ball: [0.0, 0.0, 0.0], radius: 150 mm, plane: XY, samples: 51}
      - {label: B, table_ball: [0.0, 0.0, -0.8], tool_ball: [0.0, 0.03, 0.0], radius: 150 mm, plane: YZ, samples: 51}
      - {label: C, table_ball: [0.0, 0.0, -1.0], tool_ball: [0.03, 0.0, 0.0], radius: 150 mm, plane: ZX, samples: 51}
eij:
  method: grid
  shape: [6, 6, 7]            # 252 nodes over the 380 x 380 x 760 mm workspace
  interpolation: cubic
pruning:
  observability_ratio: 0.01   # the paper's 1/100 of the largest coefficient of M
preferred: [left_ground_axial, back_ground_axial, right_bend_x, back_torsion]
solver:
  method: nonlinear           # the paper's linear least squares, then refined on the full model
simulation:
  true_errors:                # paper Table 2
    left_ground_axial: 50 um  # ES 3, Rev. 2fe
    back_ground_axial: 60 um  # ES 7, Rev. 3fe
    right_bend_x: 0.01 deg    # ES 22, Pr1: bending at the prismatic coupling of the right strut
    back_torsion: 0.05 deg    # ES 33, Pr3: torsion at the prismatic coupling of the horizontal strut
  noise: none
  seed: 1
