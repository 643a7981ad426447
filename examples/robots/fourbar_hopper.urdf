<?xml version="1.0"?>
<robot name="fourbar_hopper">
  <link name="ground"/>
  <joint name="slider" type="prismatic">
    <parent link="ground"/><child link="torso"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="20" effort="0" velocity="50"/>
  </joint>
  <link name="torso">
    <inertial><origin xyz="0 0 0.05"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.15 0.1"/></geometry></visual>
  </link>
  <joint name="hip" type="revolute">
    <parent link="torso"/><child link="thigh"/>
    <axis xyz="0 1 0"/><limit lower="-1.2" upper="1.2" effort="30" velocity="30"/>
  </joint>
  <link name="thigh">
    <inertial><origin xyz="0 0 -0.15"/><mass value="0.6"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0005"/></inertial>
    <visual><origin xyz="0 0 -0.15"/><geometry><box size="0.03 0.03 0.3"/></geometry></visual>
  </link>
  <joint name="crank_drive" type="revolute">
    <origin xyz="0 0 -0.30"/>
    <parent link="thigh"/><child link="crank"/>
    <axis xyz="0 -1 0"/><limit lower="-1.4" upper="1.0" effort="30" velocity="30"/>
  </joint>
  <link name="crank">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.05"/>
      <inertia ixx="5e-5" ixy="0" ixz="0" iyy="5e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin xyz="0 0 -0.05"/><geometry><box size="0.01 0.01 0.1"/></geometry></visual>
  </link>
  <joint name="shank_pivot" type="revolute">
    <origin xyz="0 0 -0.10"/>
    <parent link="crank"/><child link="shank"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="0" velocity="50"/>
  </joint>
  <link name="shank">
    <inertial><origin xyz="0.02 0 -0.15"/><mass value="0.4"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0004"/></inertial>
    <visual><origin xyz="0.02 0 -0.15"/><geometry><box size="0.02 0.02 0.35"/></geometry></visual>
  </link>
  <joint name="shank_rocker_end" type="fixed">
    <origin xyz="0.05 0 0"/><parent link="shank"/><child link="shank_pin"/>
  </joint>
  <link name="shank_pin"/>
  <joint name="foot_fixed" type="fixed">
    <origin xyz="0.02 0 -0.33"/><parent link="shank"/><child link="foot"/>
  </joint>
  <link name="foot">
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
  </link>
  <joint name="rocker_pivot" type="revolute">
    <origin xyz="0.06 0 -0.28"/>
    <parent link="thigh"/><child link="rocker"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="0" velocity="50"/>
  </joint>
  <link name="rocker">
    <inertial><origin xyz="-0.005 0 -0.06"/><mass value="0.05"/>
      <inertia ixx="6e-5" ixy="0" ixz="0" iyy="6e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin xyz="-0.005 0 -0.06"/><geometry><box size="0.01 0.01 0.12"/></geometry></visual>
  </link>
  <joint name="rocker_tip_fixed" type="fixed">
    <origin xyz="-0.01 0 -0.12"/><parent link="rocker"/><child link="rocker_tip"/>
  </joint>
  <link name="rocker_tip"/>
</robot>
