<?xml version="1.0"?>
<!-- A spatial three-joint arm (yaw, then two pitch joints) with a fixed tool link; the
     inertial parameters are plausible values for a 1 m reach arm of aluminium tube. -->
<robot name="spatial3">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.030" ixy="0" ixz="0" iyy="0.030" iyz="0" izz="0.024"/>
    </inertial>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.16" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="60" velocity="2.0"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0.004 -0.002 0.06" rpy="0 0 0"/>
      <mass value="2.8"/>
      <inertia ixx="0.0110" ixy="0.0002" ixz="-0.0003" iyy="0.0098" iyz="0.0001" izz="0.0072"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0.07 0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="80" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.012 0.0 0.21" rpy="0 0.05 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.0395" ixy="0.0001" ixz="0.0006" iyy="0.0402" iyz="-0.0002" izz="0.0036"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 -0.06 0.44" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="40" velocity="2.5"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.0 0.003 0.17" rpy="0.02 0 0"/>
      <mass value="1.25"/>
      <inertia ixx="0.0142" ixy="0" ixz="0.0002" iyy="0.0145" iyz="0.0001" izz="0.0013"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0 0 0.38" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.00021" ixy="0" ixz="0" iyy="0.00021" iyz="0" izz="0.00012"/>
    </inertial>
  </link>
</robot>
