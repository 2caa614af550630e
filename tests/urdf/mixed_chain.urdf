<?xml version="1.0"?>
<!-- A made-up arm for tests/urdf_pinocchio.rs: every feature the loader reads
     (docs/ROBOTS.md), in one file. A `world` root above a rotated `base`;
     on the chain from `base` to `tool`: revolute, prismatic and continuous
     joints with oblique axes (one not of unit length), tilted origins, a
     fixed joint with a massive link, inertial frames with rpy and full
     tensors; off the chain: a massive side arm behind a revolute joint
     (locked at 0) and a massive finger past the tool link (prismatic,
     locked at 0). The joint after l3 is named `l3` too: a tool at link l3
     must be found as the link (Pinocchio: the BODY frame), not the joint.
     Not a real robot: the numbers are arbitrary. -->
<robot name="mixed_chain">
  <link name="world"/>
  <link name="base">
    <inertial><mass value="5.0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0.3 -0.2 0.5" rpy="0.2 -0.4 1.1"/>
  </joint>

  <link name="l1">
    <inertial>
      <origin xyz="0.02 -0.01 0.12" rpy="0.3 0.1 -0.2"/>
      <mass value="3.2"/>
      <inertia ixx="0.031" ixy="0.002" ixz="-0.001" iyy="0.028" iyz="0.003" izz="0.012"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.3"/>
    <axis xyz="0.1 0.2 0.97"/>
    <limit lower="-3" upper="3" effort="100" velocity="2"/>
  </joint>

  <link name="l2">
    <inertial>
      <origin xyz="0.0 0.05 0.2" rpy="-0.5 0.2 0.0"/>
      <mass value="2.1"/>
      <inertia ixx="0.045" ixy="-0.003" ixz="0.002" iyy="0.041" iyz="-0.001" izz="0.009"/>
    </inertial>
  </link>
  <joint name="j2_slide" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0.0 0.25" rpy="1.2 0.0 -0.3"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-0.2" upper="0.2" effort="100" velocity="1"/>
  </joint>

  <link name="l2_cover">
    <inertial>
      <origin xyz="0.03 0.0 0.0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <joint name="l2_cover_joint" type="fixed">
    <parent link="l2"/><child link="l2_cover"/>
    <origin xyz="0.0 0.04 0.3" rpy="0.4 -0.7 0.2"/>
  </joint>

  <link name="side_arm">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0.3 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <joint name="side_joint" type="revolute">
    <parent link="l2"/><child link="side_arm"/>
    <origin xyz="0.05 0 0.1" rpy="0 1.0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>

  <link name="l3">
    <inertial>
      <origin xyz="0.01 0.02 0.15" rpy="0.1 0.2 0.3"/>
      <mass value="1.7"/>
      <inertia ixx="0.021" ixy="0.001" ixz="0.0005" iyy="0.019" iyz="-0.0007" izz="0.005"/>
    </inertial>
  </link>
  <joint name="j3_spin" type="continuous">
    <parent link="l2_cover"/><child link="l3"/>
    <origin xyz="0.0 0.0 0.05" rpy="-0.3 0.5 0.0"/>
    <axis xyz="0.3 -0.4 0.866"/>
  </joint>

  <link name="l4">
    <inertial>
      <origin xyz="0.0 -0.03 0.1" rpy="0 0 0.6"/>
      <mass value="1.1"/>
      <inertia ixx="0.008" ixy="0.0004" ixz="0" iyy="0.007" iyz="0.0002" izz="0.003"/>
    </inertial>
  </link>
  <joint name="l3" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.02 0.0 0.3" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>

  <link name="l5">
    <inertial>
      <origin xyz="0.0 0.0 0.04" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0011" iyz="0" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="j5_spin" type="continuous">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0.0 0.2 0.0" rpy="-1.5707963267948966 0 0.4"/>
    <axis xyz="1 0 0"/>
  </joint>

  <link name="tool"/>
  <joint name="tool_joint" type="fixed">
    <parent link="l5"/><child link="tool"/>
    <origin xyz="0.0 0.01 0.09" rpy="0 0.2 0"/>
  </joint>

  <link name="finger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.00005"/>
    </inertial>
  </link>
  <joint name="finger_joint" type="prismatic">
    <parent link="tool"/><child link="finger"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="1"/>
  </joint>
</robot>
