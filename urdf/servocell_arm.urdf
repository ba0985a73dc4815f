<?xml version="1.0"?>
<!-- servocell_arm: a 6-DOF industrial-style arm (shoulder, elbow, spherical wrist) written for
     servocell. Reach about 1.0 m from the shoulder axis, 18.55 kg in all. Links are solid cylinders and boxes whose
     inertias are those of the solids (I = m(3r^2+h^2)/12, m r^2/2 about the axis). At q = 0 the arm
     points straight up; every joint frame is parallel to the base frame there. -->
<robot name="servocell_arm">
  <material name="grey"><color rgba="0.62 0.64 0.67 1"/></material>
  <material name="orange"><color rgba="0.95 0.45 0.08 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="3.0"/>
      <inertia ixx="0.008575" ixy="0" ixz="0" iyy="0.008575" iyz="0" izz="0.01215"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.1"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.1"/></geometry></collision>
  </link>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0 0.08" rpy="0 0 0"/><mass value="3.5"/>
      <inertia ixx="0.0123885" ixy="0" ixz="0" iyy="0.0123885" iyz="0" izz="0.00984375"/></inertial>
    <visual><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.16"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.16"/></geometry></collision>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" effort="150" velocity="2.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="0 0 0.225" rpy="0 0 0"/><mass value="6.0"/>
      <inertia ixx="0.105787" ixy="0" ixz="0" iyy="0.105787" iyz="0" izz="0.009075"/></inertial>
    <visual><origin xyz="0 0 0.225" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.45"/></geometry><material name="orange"/></visual>
    <visual><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.07" length="0.14"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.225" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.31"/></geometry></collision>
  </link>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.16" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" effort="150" velocity="2.0"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="0 0 0.2" rpy="0 0 0"/><mass value="3.0"/>
      <inertia ixx="0.0415188" ixy="0" ixz="0" iyy="0.0415188" iyz="0" izz="0.0030375"/></inertial>
    <visual><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.4"/></geometry><material name="orange"/></visual>
    <visual><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.28"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.792527" upper="2.792527" effort="80" velocity="2.5"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="1.2"/>
      <inertia ixx="0.00112" ixy="0" ixz="0" iyy="0.00112" iyz="0" izz="0.00096"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.08"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.08"/></geometry></collision>
  </link>
  <joint name="wrist_1" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.316126" upper="3.316126" effort="28" velocity="3.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001075" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.001075"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.04" length="0.09"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.04" length="0.09"/></geometry></collision>
  </link>
  <joint name="wrist_2" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" effort="28" velocity="3.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 0.015" rpy="0 0 0"/><mass value="0.4"/>
      <inertia ixx="0.0001525" ixy="0" ixz="0" iyy="0.0001525" iyz="0" izz="0.000245"/></inertial>
    <visual><origin xyz="0 0 0.015" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.03"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.015" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.03"/></geometry></collision>
  </link>
  <joint name="wrist_3" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="28" velocity="3.0"/>
  </joint>
  <link name="tool_flange">
  </link>
  <joint name="flange" type="fixed">
    <parent link="wrist_3_link"/><child link="tool_flange"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
  </joint>
  <link name="gripper_link">
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0001525" ixy="0" ixz="0" iyy="0.0001525" iyz="0" izz="0.000125"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.05 0.06"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.05 0.06"/></geometry></collision>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="tool_flange"/><child link="gripper_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_marker">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/>
      <inertia ixx="8e-06" ixy="0" ixz="0" iyy="8e-06" iyz="0" izz="8e-06"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="marker_mount" type="fixed">
    <parent link="gripper_link"/><child link="gripper_marker"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
  </joint>
  <link name="camera_mount">
    <inertial><origin xyz="0 0 -0.02" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="2.08333e-05" ixy="0" ixz="0" iyy="2.66667e-05" iyz="0" izz="2.08333e-05"/></inertial>
    <visual><origin xyz="0 0 -0.02" rpy="0 0 0"/><geometry><box size="0.04 0.03 0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 -0.02" rpy="0 0 0"/><geometry><box size="0.04 0.03 0.04"/></geometry></collision>
  </link>
  <joint name="camera_mount_joint" type="fixed">
    <parent link="tool_flange"/><child link="camera_mount"/>
    <origin xyz="0 -0.09 0.0" rpy="0 0 0"/>
  </joint>
</robot>
