<?xml version="1.0"?>
<!-- Two links of the YAHATA Performer-MK3S as used in section 3 of the paper
     (shared/paper.md): l1 = 0.25 m, l2 = 0.215 m, m1 = 2.86 kg, m2 = 2.19 kg (section 3.1).
     The arm moves in the vertical x-z plane of this file (the paper's x-y plane, y up).
     q1 is measured from the horizontal, q2 relative to link 1, both positive upwards, so that
     the gravity torque has the paper's form C(q) = [[cos q1, cos(q1+q2)], [0, cos(q1+q2)]].
     Centres of mass: link 2 at l2/2 (chosen); link 1 at 0.0374 m from the shoulder, the value
     that makes a1/a2 of section 3.2 consistent with the masses (docs/units.md).
     Link inertias about the centre of mass: uniform rods of the link length (chosen);
     the motors' reflected inertia is in robots/mk3s/robot.toml (armature). -->
<robot name="mk3s">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.9671" upper="2.9671" effort="200" velocity="3.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.037444 0 0" rpy="0 0 0"/>
      <mass value="2.86"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.014896" iyz="0" izz="0.014896"/>
    </inertial>
    <visual>
      <origin xyz="0.125 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.03" length="0.25"/></geometry>
      <material name="orange"><color rgba="0.95 0.55 0.1 1"/></material>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6180" upper="2.6180" effort="100" velocity="3.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.1075 0 0" rpy="0 0 0"/>
      <mass value="2.19"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.008436" iyz="0" izz="0.008436"/>
    </inertial>
    <visual>
      <origin xyz="0.1075 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.025" length="0.215"/></geometry>
      <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>
    </visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.215 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
