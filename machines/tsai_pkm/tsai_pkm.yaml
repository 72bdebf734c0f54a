# Tsai 3-UPU translational PKM: what calibration needs on top of tsai_pkm.urdf.
# Format: docs/machine-format.md. Units: m and rad, or a string with a unit.
#
# Dimensions (base frame base_link: origin at the top of the machine, Z up, the tool hangs below):
#   ground U-joint centres A:    A_left = (0, -0.55, 0)   A_right = (0, 0.55, 0)   A_back = (-1.0, 0, -0.8)
#   platform U-joint centres b:  b_left = (0, -0.10, 0)   b_right = (0, 0.10, 0)   b_back = (-0.10, 0, 0)
#     (platform frame `platform`, base-aligned at home)
#   tool (spindle nose) = platform origin + (0, 0, -0.10)
#   ground revolute axes a1:     left, right: base X;  back: base Y
#   home (workspace centre):     tool (0, 0, -0.9), platform origin (0, 0, -0.8)
#   strut length q = |B - A|:    0.9178779875342911 m (left, right), 0.9 m (back) at home;
#                                over the workspace box 0.494 .. 1.356 m (left, right; corners 0.529 .. 1.356),
#                                0.710 .. 1.170 m (back; corners 0.827 .. 1.170); prismatic limits 0.45 .. 1.5 m
#
# Error sources: the paper's 36 machine ES, numbered so that the four ES of its Table 2 keep their
# numbers (3, 7, 22, 33). Tolerances from the paper's Table 1. Each ES displaces the origin frame of
# one joint (components in that frame; for L_j1 that is the leg frame F: x = ground revolute axis,
# z = strut direction). nc: true marks the parameters of the NC's vector kinematics (paper eq. 2,
# x + R b_i = A_i + q_i w_i): the A_i (ES 1-9), the b_i (ES 16-18, 25-27, 34-36) and the strut
# length offsets (ES 11, 20, 29).
# Per strut, bend_y (ES 12, 21, 30) and end_joint (ES 14, 23, 32) have no first-order effect on the
# tool anywhere: a rotation about an axis that crosses the strut line at right angles and is
# parallel to the second U-joint axis, or a shift of the platform U-joint normal to the strut, is
# taken up by the passive joints (it is reciprocal to the leg's constraint couple and to the
# actuation force). They are kept because they are real manufacturing errors; the identification
# discards them as unobservable. bend_x (ES 13, 22, 31) acts through the constraint couple away
# from the plane x = 0 (left, right) or y = 0 (back); it is the paper's "Pr1" for the right strut.
kincal_machine: 1
name: tsai_pkm
urdf: tsai_pkm.urdf
description: >-
  Tsai 3-UPU (3-RRPRR) translational PKM of the ITIA-CNR calibration paper.
  A_left (0, -0.55, 0), A_right (0, 0.55, 0), A_back (-1.0, 0, -0.8) m in the base frame (Z up);
  b_left (0, -0.10, 0), b_right (0, 0.10, 0), b_back (-0.10, 0, 0) m on the platform;
  tool 0.10 m below the platform origin; home: tool at (0, 0, -0.9) m;
  workspace 380 x 380 x 760 mm centred at the home.
base: base_link
tool: tool
actuated: [left_q, right_q, back_q]   # strut lengths |B - A| (m)
task: [x, y, z]
loops:                                # the tree hangs the platform from the left strut
  - name: right
    frames: [right_end, platform_right]
    type: full
  - name: back
    frames: [back_end, platform_back]
    type: full
workspace:                            # tool point, base frame (m)
  center: [0.0, 0.0, -0.9]
  size: [0.38, 0.38, 0.76]
home:                                 # the workspace centre; the 12 passive joints are 0 there
  left_q: 0.9178779875342911          # sqrt(0.45^2 + 0.8^2)
  right_q: 0.9178779875342911
  back_q: 0.9
error_sources:
  # --- 1-9: location of the ground U-joints (Table 1: joint location on the fixed structure) ---
  - index: 1
    name: left_ground_y
    joint: left_j1
    component: ty
    tolerance: 70 um
    nc: true
    meaning: location of the left ground U-joint, normal to the ground revolute and to the strut
  - index: 2
    name: left_ground_z
    joint: left_j1
    component: tz
    tolerance: 70 um
    nc: true
    meaning: location of the left ground U-joint along the strut
  - index: 3
    name: left_ground_axial
    joint: left_j1
    component: tx
    tolerance: 70 um
    nc: true
    preferred: true
    meaning: axial location of the ground revolute of the left strut (paper ES 3, Rev. 2fe)
  - index: 4
    name: right_ground_y
    joint: right_j1
    component: ty
    tolerance: 70 um
    nc: true
    meaning: location of the right ground U-joint, normal to the ground revolute and to the strut
  - index: 5
    name: right_ground_z
    joint: right_j1
    component: tz
    tolerance: 70 um
    nc: true
    meaning: location of the right ground U-joint along the strut
  - index: 6
    name: right_ground_axial
    joint: right_j1
    component: tx
    tolerance: 70 um
    nc: true
    meaning: axial location of the ground revolute of the right strut
  - index: 7
    name: back_ground_axial
    joint: back_j1
    component: tx
    tolerance: 70 um
    nc: true
    preferred: true
    meaning: axial location of the ground revolute of the back strut (paper ES 7, Rev. 3fe)
  - index: 8
    name: back_ground_y
    joint: back_j1
    component: ty
    tolerance: 70 um
    nc: true
    meaning: location of the back ground U-joint, normal to the ground revolute and to the strut
  - index: 9
    name: back_ground_z
    joint: back_j1
    component: tz
    tolerance: 70 um
    nc: true
    meaning: location of the back ground U-joint along the strut
  # --- 10-18: left strut ---
  - index: 10
    name: left_ground_spider
    joint: left_j2
    component: tz
    tolerance: 20 um
    nc: false
    meaning: offset between the two axes of the left ground U-joint (joint spider)
  - index: 11
    name: left_actuator
    joint: left_q
    component: offset
    tolerance: 40 um
    nc: true
    meaning: ball-screw (strut length) offset of the left strut
  - index: 12
    name: left_bend_y
    joint: left_q
    component: ry
    tolerance: 0.02 deg
    nc: false
    meaning: bending of the left strut at the prismatic coupling, about the U-joint axis parallel to left_j2 (absorbed by the passive joints, no first-order effect on the tool)
  - index: 13
    name: left_bend_x
    joint: left_q
    component: rx
    tolerance: 0.02 deg
    nc: false
    meaning: bending of the left strut at the prismatic coupling, about the ground revolute direction (x of the strut, left_j1 axis turned by left_j2)
  - index: 14
    name: left_end_joint
    joint: left_j4
    component: tx
    tolerance: 30 um
    nc: false
    meaning: lateral location of the platform-side U-joint on the left strut, along x of the strut (absorbed by the passive joints, no first-order effect on the tool)
  - index: 15
    name: left_torsion
    joint: left_q
    component: rz
    tolerance: 0.06 deg
    nc: false
    meaning: torsion of the left strut at the prismatic coupling
  - index: 16
    name: left_platform_1
    joint: left_platform
    component: tx
    tolerance: 15 um
    nc: true
    meaning: location of the left U-joint on the platform (b_left), platform X (b_left moves by -tx)
  - index: 17
    name: left_platform_2
    joint: left_platform
    component: ty
    tolerance: 15 um
    nc: true
    meaning: location of the left U-joint on the platform (b_left), platform Y (b_left moves by -ty)
  - index: 18
    name: left_platform_3
    joint: left_platform
    component: tz
    tolerance: 15 um
    nc: true
    meaning: location of the left U-joint on the platform (b_left), platform Z (b_left moves by -tz)
  # --- 19-27: right strut ---
  - index: 19
    name: right_ground_spider
    joint: right_j2
    component: tz
    tolerance: 20 um
    nc: false
    meaning: offset between the two axes of the right ground U-joint (joint spider)
  - index: 20
    name: right_actuator
    joint: right_q
    component: offset
    tolerance: 40 um
    nc: true
    meaning: ball-screw (strut length) offset of the right strut
  - index: 21
    name: right_bend_y
    joint: right_q
    component: ry
    tolerance: 0.02 deg
    nc: false
    meaning: bending of the right strut at the prismatic coupling, about the U-joint axis parallel to right_j2 (absorbed by the passive joints, no first-order effect on the tool)
  - index: 22
    name: right_bend_x
    joint: right_q
    component: rx
    tolerance: 0.02 deg
    nc: false
    preferred: true
    meaning: bending of the right strut at the prismatic coupling, about the ground revolute direction (x of the strut, right_j1 axis turned by right_j2); paper ES 22, Pr1
  - index: 23
    name: right_end_joint
    joint: right_j4
    component: tx
    tolerance: 30 um
    nc: false
    meaning: lateral location of the platform-side U-joint on the right strut, along x of the strut (absorbed by the passive joints, no first-order effect on the tool)
  - index: 24
    name: right_torsion
    joint: right_q
    component: rz
    tolerance: 0.06 deg
    nc: false
    meaning: torsion of the right strut at the prismatic coupling
  - index: 25
    name: right_platform_1
    joint: right_platform
    component: tx
    tolerance: 15 um
    nc: true
    meaning: location of the right U-joint on the platform (b_right), along x of F_right = platform X
  - index: 26
    name: right_platform_2
    joint: right_platform
    component: ty
    tolerance: 15 um
    nc: true
    meaning: location of the right U-joint on the platform (b_right), along y of F_right (normal to X and to the strut)
  - index: 27
    name: right_platform_3
    joint: right_platform
    component: tz
    tolerance: 15 um
    nc: true
    meaning: location of the right U-joint on the platform (b_right), along z of F_right (the strut direction at home)
  # --- 28-36: back strut ---
  - index: 28
    name: back_ground_spider
    joint: back_j2
    component: tz
    tolerance: 20 um
    nc: false
    meaning: offset between the two axes of the back ground U-joint (joint spider)
  - index: 29
    name: back_actuator
    joint: back_q
    component: offset
    tolerance: 40 um
    nc: true
    meaning: ball-screw (strut length) offset of the back strut
  - index: 30
    name: back_bend_y
    joint: back_q
    component: ry
    tolerance: 0.02 deg
    nc: false
    meaning: bending of the back strut at the prismatic coupling, about the U-joint axis parallel to back_j2 (absorbed by the passive joints, no first-order effect on the tool)
  - index: 31
    name: back_bend_x
    joint: back_q
    component: rx
    tolerance: 0.02 deg
    nc: false
    meaning: bending of the back strut at the prismatic coupling, about the ground revolute direction (x of the strut, back_j1 axis turned by back_j2)
  - index: 32
    name: back_end_joint
    joint: back_j4
    component: tx
    tolerance: 30 um
    nc: false
    meaning: lateral location of the platform-side U-joint on the back strut, along x of the strut (absorbed by the passive joints, no first-order effect on the tool)
  - index: 33
    name: back_torsion
    joint: back_q
    component: rz
    tolerance: 0.06 deg
    nc: false
    preferred: true
    meaning: torsion of the back strut at the prismatic coupling; paper ES 33, Pr3, torsion of the horizontal strut
  - index: 34
    name: back_platform_1
    joint: back_platform
    component: tx
    tolerance: 15 um
    nc: true
    meaning: location of the back U-joint on the platform (b_back), along x of F_back = platform Y
  - index: 35
    name: back_platform_2
    joint: back_platform
    component: ty
    tolerance: 15 um
    nc: true
    meaning: location of the back U-joint on the platform (b_back), along y of F_back = platform Z
  - index: 36
    name: back_platform_3
    joint: back_platform
    component: tz
    tolerance: 15 um
    nc: true
    meaning: location of the back U-joint on the platform (b_back), along z of F_back = platform X (the strut direction at home)

# The NC's extended inverse kinematics (strategy C of docs/compensation.md) compensates the
# torsion of the horizontal strut, as the paper's section 4 does.
nc_model:
  extended: [back_torsion]
