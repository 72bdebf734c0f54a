# 3-axis Cartesian machine tool: what calibration needs on top of machine_tool_3axis.urdf.
# Format: docs/machine-format.md. Units: m and rad, or a string with a unit.
#
# Dimensions (base frame base_link on the bed, Z up, all frames base-aligned):
#   X saddle on the bed:            travel 0 .. 1.0 m  (joint x_axis, at base_link)
#   Y cross slide on the saddle:    travel 0 .. 0.8 m  (joint y_axis, 0.25 m above base_link)
#   Z ram in the cross slide:       travel 0 .. 0.5 m  (joint z_axis, 0.15 m above the Y origin;
#                                   its reference point, joint z_carriage, is the upper guide bearing)
#   tool point: 0.40 m below the ram reference, so tool = (X, Y, Z) in base_link.
#
# Error motions (ISO 230-1; README.md has the table ISO name -> YAML name -> joint.component).
# Every error motion of an axis is a polynomial of that axis's position, zeroed at the reference
# position (x0 = 0, `constant: false`: the value at the reference belongs to the location errors,
# i.e. the squareness errors and the datum of the instrument):
#   - positioning E<A><A>: `offset` of the axis's own joint, degree 3 (c1 is the lead error);
#   - straightness and angular motions of axis A: tx/ty/tz and rx/ry/rz of the origin of the next
#     joint down the chain (the carriage frame, after the nominal motion of A), with `variable`
#     the position of A, degree 2: they move and turn everything the carriage carries, about
#     the carriage's reference point, exactly as ISO 230-1 defines them;
#   - squareness: constant rotations of the Y and Z joint origins (error sources).
# Tolerances: a medium-size machine tool before compensation: positioning 15 µm, straightness
# 10 µm, angular 30 µrad over the travel (coefficient c_k gets tolerance / (travel/2)^k), and
# squareness 50 µrad (10 µm per 200 mm).
kincal_machine: 1
name: machine_tool_3axis
urdf: machine_tool_3axis.urdf
description: 3-axis Cartesian machine tool (X 1.0 m, Y 0.8 m, Z 0.5 m) with the 21 ISO 230-1 error motions
base: base_link
tool: tool
actuated: [x_axis, y_axis, z_axis]
task: [x, y, z]
workspace:                      # tool point, 50 mm inside every travel end
  center: [0.5, 0.4, 0.25]
  size: [0.9, 0.7, 0.4]
home: {x_axis: 0.5, y_axis: 0.4, z_axis: 0.25}

error_sources:                  # the 3 squareness errors (ISO 230-1 EC(0X)Y, EB(0X)Z, EA(0Y)Z)
  - {index: 1, name: ec0y, joint: y_axis, component: rz, tolerance: 50 urad,
     meaning: "squareness of Y to X, EC(0X)Y: the Y axis turned about z"}
  - {index: 2, name: eb0z, joint: z_axis, component: ry, tolerance: 50 urad,
     meaning: "squareness of Z to X, EB(0X)Z: the Z axis turned about y"}
  - {index: 3, name: ea0z, joint: z_axis, component: rx, tolerance: 50 urad,
     meaning: "squareness of Z to Y, EA(0Y)Z: the Z axis turned about x"}

error_functions:
  # --- X axis (saddle): position x = x_axis; carriage frame = origin of y_axis ---
  - {name: exx, joint: x_axis, component: offset, basis: polynomial, degree: 3, constant: false, tolerance: 15 um}  # positioning
  - {name: eyx, joint: y_axis, variable: x_axis, component: ty, basis: polynomial, degree: 2, constant: false, tolerance: 10 um}  # straightness in Y
  - {name: ezx, joint: y_axis, variable: x_axis, component: tz, basis: polynomial, degree: 2, constant: false, tolerance: 10 um}  # straightness in Z
  - {name: eax, joint: y_axis, variable: x_axis, component: rx, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # roll
  - {name: ebx, joint: y_axis, variable: x_axis, component: ry, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # pitch
  - {name: ecx, joint: y_axis, variable: x_axis, component: rz, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # yaw
  # --- Y axis (cross slide): position y = y_axis; carriage frame = origin of z_axis ---
  - {name: eyy, joint: y_axis, component: offset, basis: polynomial, degree: 3, constant: false, tolerance: 15 um}  # positioning
  - {name: exy, joint: z_axis, variable: y_axis, component: tx, basis: polynomial, degree: 2, constant: false, tolerance: 10 um}  # straightness in X
  - {name: ezy, joint: z_axis, variable: y_axis, component: tz, basis: polynomial, degree: 2, constant: false, tolerance: 10 um}  # straightness in Z
  - {name: eay, joint: z_axis, variable: y_axis, component: rx, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # pitch
  - {name: eby, joint: z_axis, variable: y_axis, component: ry, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # roll
  - {name: ecy, joint: z_axis, variable: y_axis, component: rz, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # yaw
  # --- Z axis (ram): position z = z_axis; carriage frame = origin of z_carriage (ram reference) ---
  - {name: ezz, joint: z_axis, component: offset, basis: polynomial, degree: 3, constant: false, tolerance: 15 um}  # positioning
  - {name: exz, joint: z_carriage, variable: z_axis, component: tx, basis: polynomial, degree: 2, constant: false, tolerance: 10 um}  # straightness in X
  - {name: eyz, joint: z_carriage, variable: z_axis, component: ty, basis: polynomial, degree: 2, constant: false, tolerance: 10 um}  # straightness in Y
  - {name: eaz, joint: z_carriage, variable: z_axis, component: rx, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # tilt about X
  - {name: ebz, joint: z_carriage, variable: z_axis, component: ry, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # tilt about Y
  - {name: ecz, joint: z_carriage, variable: z_axis, component: rz, basis: polynomial, degree: 2, constant: false, tolerance: 30 urad}  # roll
