<?xml version="1.0"?>
<!-- KUKA KR 60-3 with a two-module suction gripper (docs/cell.md).
     Joint origins, axes, ranges and speeds are the KR 60-3 table; collision shapes are one
     box per link, link 6 a cylinder (the base box stops at z = 0.48, where link 1 starts, so that it does
     not overlap link 2 at the zero pose); masses are plausible guesses (arm ~680 kg).
     Frames: flange = link_6 rotated rpy (0, 90deg, 0), z out of the tool plate.
     pad_vertical faces along flange z (down when the flange points down: grasps from above);
     pad_horizontal faces along flange x (grasps from the side). tcp_* lie on each pad's
     suction surface with z along the pad normal (the approach direction into the face). -->
<robot name="kr60">
  <material name="kuka_orange"><color rgba="0.96 0.45 0.05 1"/></material>
  <material name="kuka_grey"><color rgba="0.25 0.25 0.27 1"/></material>
  <material name="steel"><color rgba="0.62 0.64 0.66 1"/></material>
  <material name="rubber"><color rgba="0.08 0.08 0.08 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0800 0.0000 0.2400" rpy="0 0 0"/>
      <mass value="250.0"/>
      <inertia ixx="12.8083" ixy="0" ixz="0" iyy="18.1333" iyz="0" izz="21.3417"/>
    </inertial>
    <visual>
      <origin xyz="-0.0800 0.0000 0.2400" rpy="0 0 0"/>
      <geometry><box size="0.800 0.620 0.480"/></geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.0800 0.0000 0.2400" rpy="0 0 0"/>
      <geometry><box size="0.800 0.620 0.480"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0.1000 0.0000 0.7350" rpy="0 0 0"/>
      <mass value="180.0"/>
      <inertia ixx="22.7175" ixy="0" ixz="0" iyy="14.4855" iyz="0" izz="29.4000"/>
    </inertial>
    <visual>
      <origin xyz="0.1000 0.0000 0.7350" rpy="0 0 0"/>
      <geometry><box size="0.840 1.120 0.510"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.1000 0.0000 0.7350" rpy="0 0 0"/>
      <geometry><box size="0.840 1.120 0.510"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.4100 -0.3000 0.0100" rpy="0 0 0"/>
      <mass value="110.0"/>
      <inertia ixx="3.0837" ixy="0" ixz="0" iyy="14.2303" iyz="0" izz="14.3807"/>
    </inertial>
    <visual>
      <origin xyz="0.4100 -0.3000 0.0100" rpy="0 0 0"/>
      <geometry><box size="1.180 0.420 0.400"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.4100 -0.3000 0.0100" rpy="0 0 0"/>
      <geometry><box size="1.180 0.420 0.400"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.0050 -0.1350 0.0400" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="6.9488" ixy="0" ixz="0" iyy="7.1947" iyz="0" izz="10.0875"/>
    </inertial>
    <visual>
      <origin xyz="0.0050 -0.1350 0.0400" rpy="0 0 0"/>
      <geometry><box size="0.830 0.810 0.520"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.0050 -0.1350 0.0400" rpy="0 0 0"/>
      <geometry><box size="0.830 0.810 0.520"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0.1200 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="35.0"/>
      <inertia ixx="0.2847" ixy="0" ixz="0" iyy="0.4947" iyz="0" izz="0.5460"/>
    </inertial>
    <visual>
      <origin xyz="0.1200 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.360 0.240 0.200"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.1200 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.360 0.240 0.200"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.0771" ixy="0" ixz="0" iyy="0.0925" iyz="0" izz="0.1056"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.220 0.190 0.160"/></geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.220 0.190 0.160"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="-0.025 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00735" ixy="0" ixz="0" iyy="0.00430" iyz="0" izz="0.00430"/>
    </inertial>
    <visual>
      <origin xyz="-0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.07" length="0.05"/></geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.07" length="0.05"/></geometry>
    </collision>
  </link>
  <link name="flange">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <link name="gripper">
    <inertial>
      <origin xyz="0.0000 0.0000 0.1125" rpy="0 0 0"/>
      <mass value="26.0"/>
      <inertia ixx="0.1704" ixy="0" ixz="0" iyy="0.1704" iyz="0" izz="0.1404"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.1125" rpy="0 0 0"/>
      <geometry><box size="0.180 0.180 0.215"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 0.1125" rpy="0 0 0"/>
      <geometry><box size="0.180 0.180 0.215"/></geometry>
    </collision>
  </link>
  <link name="pad_vertical">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0150" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0033" ixy="0" ixz="0" iyy="0.0033" iyz="0" izz="0.0064"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0150" rpy="0 0 0"/>
      <geometry><box size="0.160 0.160 0.030"/></geometry>
      <material name="rubber"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 0.0150" rpy="0 0 0"/>
      <geometry><box size="0.160 0.160 0.030"/></geometry>
    </collision>
  </link>
  <link name="pad_horizontal">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0150" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0033" ixy="0" ixz="0" iyy="0.0026" iyz="0" izz="0.0057"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0150" rpy="0 0 0"/>
      <geometry><box size="0.140 0.160 0.030"/></geometry>
      <material name="rubber"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 0.0150" rpy="0 0 0"/>
      <geometry><box size="0.140 0.160 0.030"/></geometry>
    </collision>
  </link>
  <link name="tcp_vertical">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <link name="tcp_horizontal">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>

  <joint name="A1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.228859" upper="3.228859" velocity="2.234021" effort="6000"/>
  </joint>
  <joint name="A2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.35 0 0.815" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.356194" upper="0.610865" velocity="1.780236" effort="6000"/>
  </joint>
  <joint name="A3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.85 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.757620" velocity="2.234021" effort="3000"/>
  </joint>
  <joint name="A4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.465 0 0.145" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="4.537856" effort="700"/>
  </joint>
  <joint name="A5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.355 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.076942" upper="2.076942" velocity="4.276057" effort="700"/>
  </joint>
  <joint name="A6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.17 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="5.619960" effort="400"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 1.570796326794897 0"/>
  </joint>
  <joint name="gripper_joint" type="fixed">
    <parent link="flange"/>
    <child link="gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="pad_vertical_joint" type="fixed">
    <parent link="gripper"/>
    <child link="pad_vertical"/>
    <origin xyz="0 0 0.22" rpy="0 0 0"/>
  </joint>
  <joint name="tcp_vertical_joint" type="fixed">
    <parent link="pad_vertical"/>
    <child link="tcp_vertical"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
  </joint>
  <joint name="pad_horizontal_joint" type="fixed">
    <parent link="gripper"/>
    <child link="pad_horizontal"/>
    <origin xyz="0.09 0 0.17" rpy="0 1.570796326794897 0"/>
  </joint>
  <joint name="tcp_horizontal_joint" type="fixed">
    <parent link="pad_horizontal"/>
    <child link="tcp_horizontal"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
  </joint>
</robot>
