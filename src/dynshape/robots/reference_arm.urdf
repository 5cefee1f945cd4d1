<?xml version="1.0"?>
<!--
  The reference arm: the three-revolute-joint planar arm of the paper's Fig. 2,
  reconstructed as in docs/design.md §3. It moves in the horizontal x-y plane
  (every joint axis along z), so gravity does no work on it.

  link  length [m]  mass [kg]  COM from proximal joint [m]  Izz about COM [kg m^2]
  1     0.2         10.0       0.18                         0.976
  2     0.2          3.0       0.15                         0.0685
  3     0.2          0.5       0.10                         0.019
  Out-of-plane inertias Ixx = Iyy = 0.6 Izz (they only need the triangle inequality).
  The task point (bat centre) is the frame "tip" at the end of link 3.
-->
<robot name="dynshape_reference_arm">
  <link name="base"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="170" velocity="20"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.18 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.5856" ixy="0" ixz="0" iyy="0.5856" iyz="0" izz="0.976"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.79252680319093" upper="2.79252680319093" effort="60" velocity="30"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0411" ixy="0" ixz="0" iyy="0.0411" iyz="0" izz="0.0685"/>
    </inertial>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.79252680319093" upper="2.79252680319093" effort="6.3" velocity="50"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.10 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0114" ixy="0" ixz="0" iyy="0.0114" iyz="0" izz="0.019"/>
    </inertial>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
