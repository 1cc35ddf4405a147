<?xml version="1.0"?>
<!--
  Raven II surgical robot, both arms (left = gold, right = green), kinematic model.

  Source: docs/raven2.md (the facts, with their sources S1-S5), built from S1
  (uw-biorobotics/raven2 @ d2307c5, r2_kinematics.cpp/.h, defines.h, tools.cpp).
  * Modified-DH tables of docs/raven2.md §3 turned into URDF joints by the §4 recipe: every joint axis is
    the child's z, joint variable = Raven software joint value (§1), DH offsets (205/180/25/-90 deg,
    constant theta3 = +-90 deg) baked into the joint origins as RotX(alpha_{i-1}) RotZ(offset_i).
  * Joint names are the CRTK names of §1: <arm>_shoulder, _elbow, _ins [m], _roll, _wrist,
    _jaw1, _jaw2. Limits = software limits of §6 (RAVEN grasper); velocity limits are the
    conservative values of raven_bridge/robot/joints.py (not from S1).
  * <arm>_tool = DH frame 6: origin on the jaw axis, x = jaw bisector (§7, §8).
    <arm>_needle_grasp = fixed point 10 mm along x of <arm>_tool.
  * <arm>_base = DH frame 0 at the remote centre of motion (RCM, §7), x0 up (§9).
  * raven_base: origin midway between the two RCMs, axes = the CRTK Cartesian frame of S2 (§9;
    z up, parallel for both arms). Arm spacing 0.1486 m (S5); right frame 0 = left frame 0
    rotated 180 deg about x0 (§9). Site-specific: override in raven_bridge.model.
  Inertials are placeholders (10 g) so that Pinocchio / robot_state_publisher load the model.
-->
<robot name="raven_ii">
  <material name="gold"><color rgba="0.85 0.65 0.13 1"/></material>
  <material name="green"><color rgba="0.2 0.7 0.3 1"/></material>
  <link name="raven_base">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <!-- ===================== left arm (gold, DH table 0) ===================== -->
  <!-- Arm base = DH frame 0 at the RCM (docs/raven2.md §7). Placement in raven_base is a site parameter (§9): default S5 spacing 0.1486 m along y, left arm at +y (ROS convention: x forward, y left, z up), x0 up, each z0 pointing toward the other arm so that the two workspaces overlap (with z0 pointing away, as S4 places its arms 0.6 m apart, the instruments of arms 0.15 m apart cannot meet); override via raven_bridge.model. -->
  <joint name="left_base_joint" type="fixed">
    <parent link="raven_base"/>
    <child link="left_base"/>
    <origin xyz="0 0.0743 0" rpy="1.5707963267949 -1.5707963267949 0"/>
  </joint>
  <link name="left_base">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.006 0.006 0.006"/></geometry>
      <material name="gold"/>
    </visual>
  </link>
  <!-- §4: RotX(alpha0) RotZ(theta1 offset); q = software shoulder (§1) -->
  <joint name="left_shoulder" type="revolute">
    <parent link="left_base"/>
    <child link="left_link1"/>
    <origin xyz="0 0 0" rpy="0 0 -2.70526034059121"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.5707963267949" velocity="1" effort="100"/>
  </joint>
  <link name="left_link1">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- §4: RotX(alpha1 = 75 deg) RotZ(theta2 offset) -->
  <joint name="left_elbow" type="revolute">
    <parent link="left_link1"/>
    <child link="left_link2"/>
    <origin xyz="0 0 0" rpy="-1.30899693899575 0 3.14159265358979"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.785398163397448" upper="2.35619449019234" velocity="1" effort="100"/>
  </joint>
  <link name="left_link2">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- §4: RotX(alpha2) RotZ(theta3 = const); q = d3 [m], larger = retracted (§7) -->
  <joint name="left_ins" type="prismatic">
    <parent link="left_link2"/>
    <child link="left_link3"/>
    <origin xyz="0 0 0" rpy="-3.14159265358979 -0.907571211037051 -1.5707963267949"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.23" upper="0.56" velocity="0.05" effort="100"/>
  </joint>
  <link name="left_link3">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.235" rpy="0 0 0"/>
      <geometry><cylinder length="0.47" radius="0.0042"/></geometry>
      <material name="gold"/>
    </visual>
  </link>
  <!-- §4: d4 = -0.470 m (S1 r2_kinematics.h) -->
  <joint name="left_roll" type="revolute">
    <parent link="left_link3"/>
    <child link="left_link4"/>
    <origin xyz="0 0 -0.47" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.17649923862968" upper="3.17649923862968" velocity="3" effort="10"/>
  </joint>
  <link name="left_link4">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- §4: RotX(90) RotZ(-90); frames 4 and 5 share the wrist point -->
  <joint name="left_wrist" type="revolute">
    <parent link="left_link4"/>
    <child link="left_link5"/>
    <origin xyz="0 0 0" rpy="1.5707963267949 1.5707963267949 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.22173047639603" upper="1.22173047639603" velocity="3" effort="10"/>
  </joint>
  <link name="left_link5">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.0065 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder length="0.013" radius="0.002"/></geometry>
      <material name="gold"/>
    </visual>
  </link>
  <!-- §4 option (b), §8: jaws on the frame-6 origin (Lw = 0.013 m), raw software values; jaw1 turns about -z6, jaw2 about +z6 -->
  <joint name="left_jaw1" type="revolute">
    <parent link="left_link5"/>
    <child link="left_jaw1_link"/>
    <origin xyz="0.013 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.83259571459405" upper="1.83259571459405" velocity="3" effort="10"/>
  </joint>
  <link name="left_jaw1_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.010 0.001 0.003"/></geometry>
      <material name="gold"/>
    </visual>
  </link>
  <joint name="left_jaw2" type="revolute">
    <parent link="left_link5"/>
    <child link="left_jaw2_link"/>
    <origin xyz="0.013 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.83259571459405" upper="1.83259571459405" velocity="3" effort="10"/>
  </joint>
  <link name="left_jaw2_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.010 0.001 0.003"/></geometry>
      <material name="gold"/>
    </visual>
  </link>
  <!-- §8 grasp yaw = (jaw2 - jaw1)/2 as two mimic joints in series (-jaw1/2, then +jaw2/2) so the jaw bisector is a TF frame; not software joints -->
  <joint name="left_grasp_yaw_a" type="revolute">
    <parent link="left_link5"/>
    <child link="left_grasp_yaw_link"/>
    <origin xyz="0.013 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.916297857297023" upper="0.916297857297023" velocity="1.5" effort="10"/>
    <mimic joint="left_jaw1" multiplier="-0.5" offset="0"/>
  </joint>
  <link name="left_grasp_yaw_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="left_grasp_yaw_b" type="revolute">
    <parent link="left_grasp_yaw_link"/>
    <child link="left_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.916297857297023" upper="0.916297857297023" velocity="1.5" effort="10"/>
    <mimic joint="left_jaw2" multiplier="0.5" offset="0"/>
  </joint>
  <link name="left_tool">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- Needle-grasp point 10 mm along the jaw bisector x6 (S5 'gripper' point, §4; S1 adds no fingertip offset) -->
  <joint name="left_needle_grasp_joint" type="fixed">
    <parent link="left_tool"/>
    <child link="left_needle_grasp"/>
    <origin xyz="0.01 0 0" rpy="0 0 0"/>
  </joint>
  <link name="left_needle_grasp">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <!-- ===================== right arm (green, DH table 1) ===================== -->
  <!-- Arm base = DH frame 0 at the RCM (docs/raven2.md §7). Placement in raven_base is a site parameter (§9): default S5 spacing 0.1486 m along y, left arm at +y (ROS convention: x forward, y left, z up), x0 up, each z0 pointing toward the other arm so that the two workspaces overlap (with z0 pointing away, as S4 places its arms 0.6 m apart, the instruments of arms 0.15 m apart cannot meet); override via raven_bridge.model. -->
  <joint name="right_base_joint" type="fixed">
    <parent link="raven_base"/>
    <child link="right_base"/>
    <origin xyz="0 -0.0743 0" rpy="-1.5707963267949 -1.5707963267949 0"/>
  </joint>
  <link name="right_base">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.006 0.006 0.006"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <!-- §4: RotX(alpha0) RotZ(theta1 offset); q = software shoulder (§1) -->
  <joint name="right_shoulder" type="revolute">
    <parent link="right_base"/>
    <child link="right_link1"/>
    <origin xyz="0 0 0" rpy="3.14159265358979 0 -0.436332312998582"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.5707963267949" velocity="1" effort="100"/>
  </joint>
  <link name="right_link1">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- §4: RotX(alpha1 = 75 deg) RotZ(theta2 offset) -->
  <joint name="right_elbow" type="revolute">
    <parent link="right_link1"/>
    <child link="right_link2"/>
    <origin xyz="0 0 0" rpy="1.30899693899575 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.785398163397448" upper="2.35619449019234" velocity="1" effort="100"/>
  </joint>
  <link name="right_link2">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- §4: RotX(alpha2) RotZ(theta3 = const); q = d3 [m], larger = retracted (§7) -->
  <joint name="right_ins" type="prismatic">
    <parent link="right_link2"/>
    <child link="right_link3"/>
    <origin xyz="0 0 0" rpy="0 0.907571211037051 -1.5707963267949"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.23" upper="0.56" velocity="0.05" effort="100"/>
  </joint>
  <link name="right_link3">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.235" rpy="0 0 0"/>
      <geometry><cylinder length="0.47" radius="0.0042"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <!-- §4: d4 = -0.470 m (S1 r2_kinematics.h) -->
  <joint name="right_roll" type="revolute">
    <parent link="right_link3"/>
    <child link="right_link4"/>
    <origin xyz="0 0 -0.47" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.17649923862968" upper="3.17649923862968" velocity="3" effort="10"/>
  </joint>
  <link name="right_link4">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- §4: RotX(90) RotZ(-90); frames 4 and 5 share the wrist point -->
  <joint name="right_wrist" type="revolute">
    <parent link="right_link4"/>
    <child link="right_link5"/>
    <origin xyz="0 0 0" rpy="1.5707963267949 1.5707963267949 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.22173047639603" upper="1.22173047639603" velocity="3" effort="10"/>
  </joint>
  <link name="right_link5">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.0065 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder length="0.013" radius="0.002"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <!-- §4 option (b), §8: jaws on the frame-6 origin (Lw = 0.013 m), raw software values; jaw1 turns about -z6, jaw2 about +z6 -->
  <joint name="right_jaw1" type="revolute">
    <parent link="right_link5"/>
    <child link="right_jaw1_link"/>
    <origin xyz="0.013 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.83259571459405" upper="1.83259571459405" velocity="3" effort="10"/>
  </joint>
  <link name="right_jaw1_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.010 0.001 0.003"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <joint name="right_jaw2" type="revolute">
    <parent link="right_link5"/>
    <child link="right_jaw2_link"/>
    <origin xyz="0.013 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.83259571459405" upper="1.83259571459405" velocity="3" effort="10"/>
  </joint>
  <link name="right_jaw2_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.010 0.001 0.003"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <!-- §8 grasp yaw = (jaw2 - jaw1)/2 as two mimic joints in series (-jaw1/2, then +jaw2/2) so the jaw bisector is a TF frame; not software joints -->
  <joint name="right_grasp_yaw_a" type="revolute">
    <parent link="right_link5"/>
    <child link="right_grasp_yaw_link"/>
    <origin xyz="0.013 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.916297857297023" upper="0.916297857297023" velocity="1.5" effort="10"/>
    <mimic joint="right_jaw1" multiplier="-0.5" offset="0"/>
  </joint>
  <link name="right_grasp_yaw_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="right_grasp_yaw_b" type="revolute">
    <parent link="right_grasp_yaw_link"/>
    <child link="right_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.916297857297023" upper="0.916297857297023" velocity="1.5" effort="10"/>
    <mimic joint="right_jaw2" multiplier="0.5" offset="0"/>
  </joint>
  <link name="right_tool">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <!-- Needle-grasp point 10 mm along the jaw bisector x6 (S5 'gripper' point, §4; S1 adds no fingertip offset) -->
  <joint name="right_needle_grasp_joint" type="fixed">
    <parent link="right_tool"/>
    <child link="right_needle_grasp"/>
    <origin xyz="0.01 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_needle_grasp">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
</robot>
