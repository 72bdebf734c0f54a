# Beyond the paper: the same four injected errors, measured with nine ball-bar circles instead
# of three (three planes, several heights and offsets, other tool-ball positions), with the ball
# bar's datasheet noise. Compare the standard deviations with
#   kincal run machines/tsai_pkm/paper_experiment.yaml --noise datasheet
# (units: SI unless a unit is written).
kincal_experiment: 1
description: nine ball-bar circles (459 readings) with datasheet noise; the paper's errors
machine: tsai_pkm
instruments:
  - label: bb
    type: ballbar
    errors: shared
    setups:
      - {label: A, table_ball: [0.0, 0.0, -0.9], tool_ball: [0.0, 0.0, 0.0], radius: 150 mm, plane: XY, samples: 51}
      - {label: B, table_ball: [0.0, 0.0, -0.8], tool_ball: [0.0, 0.03, 0.0], radius: 150 mm, plane: YZ, samples: 51}
      - {label: C, table_ball: [0.0, 0.0, -1.0], tool_ball: [0.03, 0.0, 0.0], radius: 150 mm, plane: ZX, samples: 51}
      - {label: D, table_ball: [0.0, 0.0, -0.65], tool_ball: [0.03, 0.03, 0.0], radius: 150 mm, plane: XY, samples: 51}
      - {label: E, table_ball: [0.0, 0.0, -1.15], tool_ball: [-0.03, 0.0, 0.0], radius: 150 mm, plane: XY, samples: 51}
      - {label: F, table_ball: [0.1, 0.0, -0.9], tool_ball: [0.0, -0.03, 0.0], radius: 150 mm, plane: YZ, samples: 51}
      - {label: G, table_ball: [-0.1, 0.0, -0.9], tool_ball: [0.0, 0.0, 0.03], radius: 150 mm, plane: YZ, samples: 51}
      - {label: H, table_ball: [0.0, 0.1, -0.9], tool_ball: [0.0, 0.0, -0.03], radius: 150 mm, plane: ZX, samples: 51}
      - {label: I, table_ball: [0.0, -0.1, -0.9], tool_ball: [0.03, 0.0, 0.0], radius: 150 mm, plane: ZX, samples: 51}
eij: {method: exact}
preferred: [left_ground_axial, back_ground_axial, right_bend_x, back_torsion]
simulation:
  true_errors: {left_ground_axial: 50 um, back_ground_axial: 60 um, right_bend_x: 0.01 deg, back_torsion: 0.05 deg}
  noise: datasheet
  seed: 1
