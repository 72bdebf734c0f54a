<?xml version="1.0"?>
<!--
  Five-axis table-table machine tool (A trunnion carrying a C table; X Y Z on the spindle side),
  nominal geometry for kincal; calibration data (actuated axes, tool-axis task, workspace, the
  ISO 230-7 location errors of A and C, the squareness of X Y Z) is in machine_tool_5axis_ac.yaml
  (see README.md). Units: m, rad.

  Root bed: machine coordinates, X Y Z along the linear axes, origin on the A axis (the tool point
  is at the origin when X = Y = Z = 0). Base frame table: the C table's top at its centre, the
  workpiece frame in which the tool-axis task x y z i j k is given.

  Table side:
    bed      -a_axis-> trunnion   revolute about x, A -10 .. 110 deg (the A axis through the origin)
    trunnion -c_axis-> table      continuous about z, 0.05 m below the A axis (the A-C offset):
                                  the table top, when A = 0, is 50 mm below the A axis
  Spindle side (all frames bed-aligned):
    bed      -x_axis-> x_slide    prismatic along x, -0.3 .. 0.3 m
    x_slide  -y_axis-> y_slide    prismatic along y, -0.3 .. 0.3 m
    y_slide  -z_axis-> z_ram      prismatic along z, -0.3 .. 0.35 m
    z_ram    -tool_joint-> tool   fixed, identity: the tool point is (X, Y, Z) in bed, tool z = bed z

  The tool axis in the table frame is Rz(-C) Rx(-A) e_z = (sin A sin C, sin A cos C, cos A).
  Links are massless in the model: each has a tiny <inertial> only so that URDF parsers accept it.
-->
<robot name="machine_tool_5axis_ac">
  <!-- machine bed: machine coordinates X Y Z, origin on the A axis -->
  <link name="bed">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- A trunnion (cradle) -->
  <link name="trunnion">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- C table: the workpiece (base) frame -->
  <link name="table">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- X slide -->
  <link name="x_slide">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- Y slide -->
  <link name="y_slide">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- Z ram (spindle head) -->
  <link name="z_ram">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- tool point: gauge line of the tool, z along the spindle (up, into it) -->
  <link name="tool">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>

  <joint name="a_axis" type="revolute">
    <parent link="bed"/>
    <child link="trunnion"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.17453292519943295" upper="1.9198621771937625" effort="10000" velocity="1.0"/>
  </joint>
  <joint name="c_axis" type="continuous">
    <parent link="trunnion"/>
    <child link="table"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="x_axis" type="prismatic">
    <parent link="bed"/>
    <child link="x_slide"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.3" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="y_axis" type="prismatic">
    <parent link="x_slide"/>
    <child link="y_slide"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.3" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="z_axis" type="prismatic">
    <parent link="y_slide"/>
    <child link="z_ram"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="0.35" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="z_ram"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
