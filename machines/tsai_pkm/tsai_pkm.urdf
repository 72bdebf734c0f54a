<?xml version="1.0"?>
<!--
  Tsai 3-UPU translational parallel kinematic machine (3-RRPRR), after the ITIA-CNR deburring
  PKM of the paper "A general approach for geometrical calibration of machinery and its
  application to a parallel kinematic manipulator" (see README.md).
  Nominal geometry for kincal; calibration data (actuated joints, loops, workspace, error
  sources) is in tsai_pkm.yaml. Units: m, rad.

  Base frame base_link: origin at the top of the machine, Z up; the tool hangs below.
  Ground U-joint centres A (base frame):       A_left  = (0, -0.55, 0)
                                                A_right = (0,  0.55, 0)
                                                A_back  = (-1.0, 0, -0.8)
  Platform U-joint centres b (platform frame):  b_left  = (0, -0.10, 0)
                                                b_right = (0,  0.10, 0)
                                                b_back  = (-0.10, 0, 0)
  Tool (spindle nose) = platform origin + (0, 0, -0.10).
  Home (workspace centre): platform at (0, 0, -0.8), base-aligned; tool at (0, 0, -0.9).
  Workspace (tool point): box centred at (0, 0, -0.9), size 0.38 x 0.38 x 0.76 m.

  Each strut L (left, right, back) is R R P R R:
    L_j1 (ground revolute, axis a1 = x of the leg frame F: base X for left/right, base Y for back)
    L_j2 (second ground U-joint axis, y of F)
    L_q  (actuated prismatic along the strut, coupling 0.35 m from A; value = strut length |B - A|)
    L_j4 (platform U-joint axis parallel to L_j2)
    L_j5 (platform U-joint axis parallel to L_j1 when the platform is not rotated)
  Leg frame F: x = a1, z = s = (B_home - A) / |B_home - A|, y = z x x (a1 is normal to s).
  This meets Tsai's condition (per strut: last revolute parallel to the first, the two middle
  ones parallel to each other), so the platform only translates.

  The kinematic tree hangs the platform from the left strut (fixed joint left_platform: left_end ->
  platform). The right and back struts are closed by the loops right_end = platform_right and
  back_end = platform_back; the links platform_right / platform_back are placed on the platform by
  the fixed joints right_platform / back_platform (the location of those U-joints on the platform).
  (The joints are not named like their child links: pinocchio refuses a frame name that is both a
  joint and a link, "several frames match".)
  Links are massless in the model: each has a tiny <inertial> only so that URDF parsers accept it.
-->
<robot name="tsai_pkm">
  <!-- fixed frame: origin at the top of the machine, Z up; the tool hangs below -->
  <link name="base_link">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>

  <!-- ===== left strut: A = (0 -0.55 0), B at home = (0 -0.1 -0.8), home length 0.9178779875342911 m ===== -->
  <!-- leg frame F: x = ground revolute axis (1 0 0), z = strut direction s = (0.000000, 0.490261, -0.871576), y = z x x -->
  <!-- spider of the ground U-joint -->
  <link name="left_spider_ground">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- lower strut (ball-screw housing) -->
  <link name="left_strut_lower">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- upper strut (ball-screw nut side), origin at the prismatic coupling -->
  <link name="left_strut_upper">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- spider of the platform U-joint, origin at B -->
  <link name="left_spider_platform">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- strut end fixed to the platform-side revolute, origin at B, axes of F at home -->
  <link name="left_end">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="left_j1" type="revolute">
    <parent link="base_link"/>
    <child link="left_spider_ground"/>
    <origin xyz="0 -0.55 0" rpy="-2.6292031932790554 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <joint name="left_j2" type="revolute">
    <parent link="left_spider_ground"/>
    <child link="left_strut_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <!-- actuated: the joint value is the strut length q = |B - A| (coupling 0.35 m from A) -->
  <joint name="left_q" type="prismatic">
    <parent link="left_strut_lower"/>
    <child link="left_strut_upper"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.45" upper="1.5" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="left_j4" type="revolute">
    <parent link="left_strut_upper"/>
    <child link="left_spider_platform"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <joint name="left_j5" type="revolute">
    <parent link="left_spider_platform"/>
    <child link="left_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>

  <!-- ===== right strut: A = (0 0.55 0), B at home = (0 0.1 -0.8), home length 0.9178779875342911 m ===== -->
  <!-- leg frame F: x = ground revolute axis (1 0 0), z = strut direction s = (0.000000, -0.490261, -0.871576), y = z x x -->
  <!-- spider of the ground U-joint -->
  <link name="right_spider_ground">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- lower strut (ball-screw housing) -->
  <link name="right_strut_lower">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- upper strut (ball-screw nut side), origin at the prismatic coupling -->
  <link name="right_strut_upper">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- spider of the platform U-joint, origin at B -->
  <link name="right_spider_platform">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- strut end fixed to the platform-side revolute, origin at B, axes of F at home -->
  <link name="right_end">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="right_j1" type="revolute">
    <parent link="base_link"/>
    <child link="right_spider_ground"/>
    <origin xyz="0 0.55 0" rpy="2.6292031932790554 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <joint name="right_j2" type="revolute">
    <parent link="right_spider_ground"/>
    <child link="right_strut_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <!-- actuated: the joint value is the strut length q = |B - A| (coupling 0.35 m from A) -->
  <joint name="right_q" type="prismatic">
    <parent link="right_strut_lower"/>
    <child link="right_strut_upper"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.45" upper="1.5" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="right_j4" type="revolute">
    <parent link="right_strut_upper"/>
    <child link="right_spider_platform"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <joint name="right_j5" type="revolute">
    <parent link="right_spider_platform"/>
    <child link="right_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>

  <!-- ===== back strut: A = (-1 0 -0.8), B at home = (-0.1 0 -0.8), home length 0.9 m ===== -->
  <!-- leg frame F: x = ground revolute axis (0 1 0), z = strut direction s = (1.000000, 0.000000, 0.000000), y = z x x -->
  <!-- spider of the ground U-joint -->
  <link name="back_spider_ground">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- lower strut (ball-screw housing) -->
  <link name="back_strut_lower">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- upper strut (ball-screw nut side), origin at the prismatic coupling -->
  <link name="back_strut_upper">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- spider of the platform U-joint, origin at B -->
  <link name="back_spider_platform">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- strut end fixed to the platform-side revolute, origin at B, axes of F at home -->
  <link name="back_end">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="back_j1" type="revolute">
    <parent link="base_link"/>
    <child link="back_spider_ground"/>
    <origin xyz="-1 0 -0.8" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <joint name="back_j2" type="revolute">
    <parent link="back_spider_ground"/>
    <child link="back_strut_lower"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <!-- actuated: the joint value is the strut length q = |B - A| (coupling 0.35 m from A) -->
  <joint name="back_q" type="prismatic">
    <parent link="back_strut_lower"/>
    <child link="back_strut_upper"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.45" upper="1.5" effort="10000" velocity="0.5"/>
  </joint>
  <joint name="back_j4" type="revolute">
    <parent link="back_strut_upper"/>
    <child link="back_spider_platform"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>
  <joint name="back_j5" type="revolute">
    <parent link="back_spider_platform"/>
    <child link="back_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="1000" velocity="1"/>
  </joint>

  <!-- ===== moving platform: base-aligned at home, origin at (0, 0, -0.8) ===== -->
  <!-- moving platform; b_left = (0, -0.1, 0), b_right = (0, 0.1, 0), b_back = (-0.1, 0, 0) -->
  <link name="platform">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <!-- tree joint: the platform hangs from the left strut end (origin = inverse of (R_F_left, b_left)) -->
  <joint name="left_platform" type="fixed">
    <parent link="left_end"/>
    <child link="platform"/>
    <origin xyz="0 -0.08715755371245493 0.0490261239632559" rpy="2.6292031932790554 0 0"/>
  </joint>
  <!-- platform U-joint seat of the right strut: loop frame, coincides with right_end -->
  <link name="platform_right">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="right_platform" type="fixed">
    <parent link="platform"/>
    <child link="platform_right"/>
    <origin xyz="0 0.1 0" rpy="2.6292031932790554 0 0"/>
  </joint>
  <!-- platform U-joint seat of the back strut: loop frame, coincides with back_end -->
  <link name="platform_back">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="back_platform" type="fixed">
    <parent link="platform"/>
    <child link="platform_back"/>
    <origin xyz="-0.1 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <!-- spindle nose, 0.1 m below the platform origin; (0, 0, -0.9) at home -->
  <link name="tool">
    <inertial><mass value="0.001"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="platform"/>
    <child link="tool"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
  </joint>
</robot>
