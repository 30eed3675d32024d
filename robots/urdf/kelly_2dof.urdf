<?xml version="1.0"?>
<!--
  Direct-drive 2-DOF arm of Kelly, Santibanez and Loria, "Control of Robot
  Manipulators in Joint Space" (the arm of Gorji and Yazdanpanah, section 5).
  Both joints rotate about parallel horizontal axes (y); q = 0 hangs straight
  down (-z). Link 1: l1 = 0.45 m, lc1 = 0.091 m, m1 = 23.902 kg, I1 = 1.266 kg m^2.
  Link 2: l2 = 0.45 m, lc2 = 0.048 m, m2 = 3.880 kg, I2 = 0.093 kg m^2.
  I1, I2 are about the centres of mass, about the axis of rotation (iyy). The
  other two principal moments only make the inertia physical; they do not enter
  the planar dynamics. Viscous friction b1 = 2.288, b2 = 0.175 N m s. Motor
  limits DM1200-A 200 N m (shoulder), DM1015-B 15 N m (elbow). Coulomb friction
  of the paper's scenario belongs to the scenario, not to this file.
-->
<robot name="kelly_2dof">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 -0.08 0.15" rpy="0 0 0"/>
      <geometry><box size="0.16 0.06 0.60"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="200" velocity="10"/>
    <dynamics damping="2.288" friction="0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.091" rpy="0 0 0"/>
      <mass value="23.902"/>
      <inertia ixx="1.266" ixy="0" ixz="0" iyy="1.266" iyz="0" izz="0.05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.45"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.08"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="15" velocity="10"/>
    <dynamics damping="0.175" friction="0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.048" rpy="0 0 0"/>
      <mass value="3.880"/>
      <inertia ixx="0.093" ixy="0" ixz="0" iyy="0.093" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.45"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
</robot>
