# Five-axis table-table machine tool (A trunnion carrying a C table): what calibration needs on top
# of machine_tool_5axis_ac.urdf. Format: docs/machine-format.md. Units: m and rad, or a string with a unit.
#
# Dimensions (README.md has the table): machine coordinates X Y Z in bed, origin on the A axis;
# A about x (-10 .. 110 deg), C about z (continuous), the C table top 50 mm below the A axis;
# X -0.3 .. 0.3, Y -0.3 .. 0.3, Z -0.3 .. 0.35 m. Base frame: the C table (the workpiece frame).
#
# Task: the tool position and the tool axis (i, j, k) in the workpiece frame (CAM/CL-data
# convention, the rotation about the tool axis free): five commands for five axes. The tool
# axis is (sin A sin C, sin A cos C, cos A): at A = 0 it is the C axis, which the task then does
# not determine; the NC keeps C at its previous command (kincal/model/tool_axis.py).
#
# Error sources (README.md has the table ISO 230-7 name -> YAML name -> joint.component):
#   - the location errors of C relative to A (EX0C, EY0C, EA0C, EB0C) and of A relative to the
#     linear axes (EY0A, EZ0A, EB0A, EC0A), the zero offsets of A and C (EA0A, EC0C) and the A-C
#     offset along the C axis (the table's height below A);
#   - the squareness of the linear axes (EC0Y, EB0Z, EA0Z, ISO 230-1).
# Tolerances: a medium-size five-axis machine before its kinematics is measured: rotary-axis
# positions 20 µm, their tilts 30 µrad (6 arcsec), zero offsets 50 µrad, linear squareness 30 µrad.
# The rotary-axis location errors and zero offsets are what a five-axis NC's kinematics table holds
# (nc: true); the linear squareness is not (strategy C compensates it by the extended inverse kinematics).
kincal_machine: 1
name: machine_tool_5axis_ac
urdf: machine_tool_5axis_ac.urdf
description: five-axis table-table machine tool (A trunnion, C table; X Y Z on the spindle) with the ISO 230-7 location errors
base: table
tool: tool
actuated: [x_axis, y_axis, z_axis, a_axis, c_axis]
task: [x, y, z, i, j, k]
workspace:                      # the tool point over the table (workpiece frame) and the tool axis
  center: [0.0, 0.0, 0.05, 0.0, 0.0, 0.5]    # i, j in -1 .. 1, k in 0 .. 1: every tool axis tilted 0 .. 90 deg
  size: [0.24, 0.24, 0.1, 2.0, 2.0, 1.0]      # (a direction is inside when its ray meets the i j k box)
home: {x_axis: 0.0, y_axis: 0.0, z_axis: 0.0, a_axis: 45 deg, c_axis: 0.0}   # A away from its singularity at 0
nc_model:
  extended: [ec0y, eb0z, ea0z]  # the NC's kinematics table has no squareness: strategy C corrects it

error_sources:
  # --- C axis relative to the A axis (in the A trunnion's frame) ---
  - {index: 1, name: ex0c, joint: c_axis, component: tx, tolerance: 20 um, nc: true, meaning: "EX0C: position of the C axis in X"}
  - {index: 2, name: ey0c, joint: c_axis, component: ty, tolerance: 20 um, nc: true, meaning: "EY0C: position of the C axis in Y (offset between the A and C axes)"}
  - {index: 3, name: ea0c, joint: c_axis, component: rx, tolerance: 30 urad, nc: true, meaning: "EA0C: squareness of C to Y, the C axis turned about X"}
  - {index: 4, name: eb0c, joint: c_axis, component: ry, tolerance: 30 urad, nc: true, meaning: "EB0C: squareness of C to X, the C axis turned about Y"}
  - {index: 5, name: ac_offset, joint: c_axis, component: tz, tolerance: 20 um, nc: true, meaning: "A-C offset: the table top's distance below the A axis, along C"}
  - {index: 6, name: ec0c, joint: c_axis, component: offset, tolerance: 50 urad, nc: true, meaning: "EC0C: zero offset of C"}
  # --- A axis relative to the linear axes (in the bed's frame) ---
  - {index: 7, name: ey0a, joint: a_axis, component: ty, tolerance: 20 um, nc: true, meaning: "EY0A: position of the A axis in Y"}
  - {index: 8, name: ez0a, joint: a_axis, component: tz, tolerance: 20 um, nc: true, meaning: "EZ0A: position of the A axis in Z"}
  - {index: 9, name: eb0a, joint: a_axis, component: ry, tolerance: 30 urad, nc: true, meaning: "EB0A: squareness of A to Z, the A axis turned about Y"}
  - {index: 10, name: ec0a, joint: a_axis, component: rz, tolerance: 30 urad, nc: true, meaning: "EC0A: squareness of A to Y, the A axis turned about Z"}
  - {index: 11, name: ea0a, joint: a_axis, component: offset, tolerance: 50 urad, nc: true, meaning: "EA0A: zero offset of A"}
  # --- squareness of the linear axes (ISO 230-1) ---
  - {index: 12, name: ec0y, joint: y_axis, component: rz, tolerance: 30 urad, meaning: "EC(0X)Y: squareness of Y to X, the Y axis turned about z"}
  - {index: 13, name: eb0z, joint: z_axis, component: ry, tolerance: 30 urad, meaning: "EB(0X)Z: squareness of Z to X, the Z axis turned about y"}
  - {index: 14, name: ea0z, joint: z_axis, component: rx, tolerance: 30 urad, meaning: "EA(0Y)Z: squareness of Z to Y, the Z axis turned about x"}
