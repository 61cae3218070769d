<?xml version="1.0"?>
<!-- A 6-axis industrial arm of the 6 kg payload class, written for ffn after the public data
     sheet of the KUKA KR 6 R900 sixx (KR AGILUS): A2 axis 400 mm above the base and 25 mm in
     front of A1, upper arm 455 mm, forearm offset 35 mm and length 420 mm to the wrist
     centre, 80 mm from the wrist centre to the flange (reach about 0.9 m); axis ranges
     A1 +-170, A2 -190..+45, A3 -120..+156, A4 +-185, A5 +-120, A6 +-350 deg and top speeds
     360, 300, 360, 381, 388, 615 deg/s, re-zeroed to this file's zero posture (upper arm
     vertical, forearm horizontal), directions chosen.
     Masses (30 kg moving, base not modelled; the data sheet gives 52 kg in all), centres of
     mass and inertias are chosen: boxes of each link's size, plausible for the class, not
     KUKA's data. Effort limits are the rated torques chosen in robot.toml. -->
<robot name="kr6r900">
  <link name="base_link">
    <visual><origin xyz="0 0 -0.05"/><geometry><cylinder radius="0.13" length="0.1"/></geometry>
      <material name="base"><color rgba="0.2 0.2 0.2 1"/></material></visual>
  </link>
  <joint name="a1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="90" velocity="6.28"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.01 0.0 0.25"/><mass value="12.0"/>
      <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.08"/></inertial>
    <visual><origin xyz="0.0 0.0 0.2"/><geometry><box size="0.2 0.18 0.4"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material></visual>
  </link>
  <joint name="a2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.025 0 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.7453" upper="2.3562" effort="130" velocity="5.24"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.0 -0.03 0.22"/><mass value="9.0"/>
      <inertia ixx="0.165" ixy="0" ixz="0" iyy="0.16" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="0.0 -0.03 0.2275"/><geometry><box size="0.1 0.12 0.455"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material></visual>
  </link>
  <joint name="a3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.455" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.6652" upper="1.1519" effort="60" velocity="6.28"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.08 0.0 0.035"/><mass value="5.0"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/></inertial>
    <visual><origin xyz="0.07 0.0 0.035"/><geometry><box size="0.26 0.11 0.11"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material></visual>
  </link>
  <joint name="a4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.17 0 0.035" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.2289" upper="3.2289" effort="20" velocity="6.65"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0.12 0.0 0.0"/><mass value="2.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/></inertial>
    <visual><origin xyz="0.125 0.0 0.0"/><geometry><box size="0.25 0.08 0.08"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material></visual>
  </link>
  <joint name="a5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="20" velocity="6.77"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0.03 0.0 0.0"/><mass value="1.2"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0015"/></inertial>
    <visual><origin xyz="0.03 0.0 0.0"/><geometry><box size="0.07 0.07 0.07"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material></visual>
  </link>
  <joint name="a6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" effort="12" velocity="10.73"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0.01 0.0 0.0"/><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="0.01 0.0 0.0"/><geometry><box size="0.02 0.063 0.063"/></geometry>
      <material name="orange"><color rgba="1.0 0.45 0.0 1"/></material></visual>
  </link>
  <joint name="flange" type="fixed"><parent link="link6"/><child link="tool0"/>
    <origin xyz="0.020 0 0" rpy="0 0 0"/></joint>
  <link name="tool0"/>
</robot>
