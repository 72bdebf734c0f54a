<?xml version="1.0"?>
<!--
  3-axis Cartesian machine tool (vertical milling machine, serial X-Y-Z), nominal geometry for
  kincal; calibration data (actuated axes, workspace, the 21 ISO 230-1 error motions) is in
  machine_tool_3axis.yaml (see README.md). Units: m, rad.

  Base frame base_link: on the machine bed, at the tool point when every axis is at its
  reference position (X = Y = Z = 0); X along the bed, Y across it, Z up. All frames are
  base-aligned (rpy 0), so the tool point in base_link is exactly (X, Y, Z).

  Chain (travels from the axis limits):
    base_link -x_axis-> x_slide    prismatic along base x, X 0 .. 1.0 m   (saddle on the bed)
    x_slide   -y_axis-> y_slide    prismatic along base y, Y 0 .. 0.8 m   (cross slide on the saddle)
                                   joint origin 0.25 m above base_link: the Y guideways' level
    y_slide   -z_axis-> z_ram      prismatic along base z, Z 0 .. 0.5 m   (ram in the cross slide)
                                   joint origin 0.15 m above the Y origin (0.40 m above base_link):
                                   the ram's upper guide bearing, the reference point of the ram
    z_ram     -z_carriage-> ram_reference   fixed, identity: carries the Z axis's error motions
                                   (applied at the ram's reference point, after the Z motion)
    ram_reference -tool_joint-> tool  fixed, 0.40 m below the ram reference (spindle nose +
                                   gauge length of the tool); tool point = (X, Y, Z)

  Abbe arms at the tool point: X's angular errors act about the Y guideway level (arm
  (0, Y, Z - 0.25)), Y's about the ram bearing (arm (0, 0, Z - 0.40)), Z's about the ram
  reference (arm (0, 0, -0.40), plus the reflector's offset on the tool).
  Links are massless in the model: each has a tiny <inertial> only so that URDF parsers accept it.
-->
<robot name="machine_tool_3axis">
  <!-- machine bed -->
  <link name="base_link">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- saddle (X slide) -->
  <link name="x_slide">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- cross slide (Y slide) -->
  <link name="y_slide">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- ram (Z slide) -->
  <link name="z_ram">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- the ram's reference point (upper guide bearing) -->
  <link name="ram_reference">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- tool point (gauge line of the tool) -->
  <link name="tool">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>

  <joint name="x_axis" type="prismatic">
    <parent link="base_link"/>
    <child link="x_slide"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="1.0" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="y_axis" type="prismatic">
    <parent link="x_slide"/>
    <child link="y_slide"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.8" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="z_axis" type="prismatic">
    <parent link="y_slide"/>
    <child link="z_ram"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.5" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="z_carriage" type="fixed">
    <parent link="z_ram"/>
    <child link="ram_reference"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="ram_reference"/>
    <child link="tool"/>
    <origin xyz="0 0 -0.40" rpy="0 0 0"/>
  </joint>
</robot>
