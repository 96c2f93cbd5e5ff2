<?xml version="1.0"?>
<!-- A seven-joint arm with the proportions of a collaborative research arm (about 0.85 m
     reach, 18 kg), every number chosen for this package; a fixed hand on the last link. -->
<robot name="arm7">
  <link name="link0">
    <inertial>
      <origin xyz="-0.04 0 0.06" rpy="0 0 0"/>
      <mass value="4.2"/>
      <inertia ixx="0.021" ixy="0.0" ixz="0.003" iyy="0.027" iyz="0.0" izz="0.025"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="link0"/>
    <child link="link1"/>
    <origin xyz="0 0 0.34" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.85" upper="2.85" effort="80" velocity="2.3"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.035 -0.07" rpy="0 0 0"/>
      <mass value="3.9"/>
      <inertia ixx="0.07" ixy="0.0" ixz="0.0" iyy="0.068" iyz="0.018" izz="0.011"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="80" velocity="2.3"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 -0.07 0.035" rpy="0 0 0"/>
      <mass value="3.8"/>
      <inertia ixx="0.071" ixy="0.0" ixz="0.0" iyy="0.012" iyz="-0.019" izz="0.069"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.31 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.85" upper="2.85" effort="80" velocity="2.3"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.04 0.028 -0.065" rpy="0 0 0"/>
      <mass value="3.1"/>
      <inertia ixx="0.037" ixy="-0.005" ixz="-0.0042" iyy="0.036" iyz="-0.004" izz="0.018"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.085 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="-0.08" effort="80" velocity="2.3"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.052 0.104 0.027" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.026" ixy="0.0078" ixz="-0.0012" iyy="0.019" iyz="0.0084" izz="0.028"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.085 0.39 0" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.85" upper="2.85" effort="80" velocity="2.3"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0.04 -0.11" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.035" ixy="-0.0005" ixz="0.0" iyy="0.029" iyz="-0.0044" izz="0.0085"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.02" upper="3.7" effort="80" velocity="2.3"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.05 -0.012 -0.01" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.0021" ixy="0.0001" ixz="-0.0012" iyy="0.0039" iyz="0.0002" izz="0.0045"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.09 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.85" upper="2.85" effort="80" velocity="2.3"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0.001 0 0.08" rpy="0 0 0"/>
      <mass value="0.62"/>
      <inertia ixx="0.0011" ixy="0.0" ixz="0.0" iyy="0.001" iyz="0.0" izz="0.00085"/>
    </inertial>
  </link>
  <joint name="hand_mount" type="fixed">
    <parent link="link7"/>
    <child link="hand"/>
    <origin xyz="0 0 0.105" rpy="0 0 -0.7853981634"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="-0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.78"/>
      <inertia ixx="0.0024" ixy="0.0" ixz="0.0" iyy="0.00055" iyz="0.0" izz="0.0023"/>
    </inertial>
  </link>
</robot>
