<?xml version="1.0"?>
<!-- Revolute-Revolute Manipulator (RRBot), written for rrbot-lab from the
     gazebo_ros_demos rrbot.xacro (BSD licence) with every physical number
     unchanged: mass 1 kg, width 0.1 m, heights 2 / 1 / 1 m, axle offset
     0.05 m, camera box 0.05 m, box inertias m/12 (w^2 + h^2), joint damping 0.7.
     xacro expressions are evaluated; the hokuyo mesh is replaced by its
     0.1 m collision box (no mesh files needed). This file is the single
     source of the robot's physics: MuJoCo loads it, the `gazebo` parameter
     set is computed from it, and ROS serves it as /robot_description. -->
<robot name="rrbot">

  <material name="black"><color rgba="0.0 0.0 0.0 1.0"/></material>
  <material name="orange"><color rgba="1.0 0.42352941 0.03921569 1.0"/></material>
  <material name="red"><color rgba="0.8 0.0 0.0 1.0"/></material>
  <material name="grey"><color rgba="0.2 0.2 0.2 1.0"/></material>

  <!-- Used for fixing robot to the world -->
  <link name="world"/>

  <joint name="fixed" type="fixed">
    <parent link="world"/>
    <child link="link1"/>
  </joint>

  <!-- Base link: the 2 m pole -->
  <link name="link1">
    <collision>
      <origin xyz="0 0 1" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 2"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 1" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 2"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0 0 1" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.33416666666666667" ixy="0.0" ixz="0.0"
               iyy="0.33416666666666667" iyz="0.0" izz="0.0016666666666666668"/>
    </inertial>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.1 1.95" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.7"/>
  </joint>

  <!-- Middle link -->
  <link name="link2">
    <collision>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 1"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 1"/></geometry>
      <material name="black"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.08416666666666667" ixy="0.0" ixz="0.0"
               iyy="0.08416666666666667" iyz="0.0" izz="0.0016666666666666668"/>
    </inertial>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.1 0.9" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.7"/>
  </joint>

  <!-- Top link -->
  <link name="link3">
    <collision>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 1"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 1"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.08416666666666667" ixy="0.0" ixz="0.0"
               iyy="0.08416666666666667" iyz="0.0" izz="0.0016666666666666668"/>
    </inertial>
  </link>

  <joint name="hokuyo_joint" type="fixed">
    <axis xyz="0 1 0"/>
    <origin xyz="0 0 0.975" rpy="0 0 0"/>
    <parent link="link3"/>
    <child link="hokuyo_link"/>
  </joint>

  <!-- Hokuyo laser (its mesh replaced by its collision box) -->
  <link name="hokuyo_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <inertial>
      <mass value="1e-5"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <joint name="camera_joint" type="fixed">
    <axis xyz="0 1 0"/>
    <origin xyz="0.05 0 0.9" rpy="0 0 0"/>
    <parent link="link3"/>
    <child link="camera_link"/>
  </joint>

  <!-- Camera -->
  <link name="camera_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.05"/></geometry>
      <material name="red"/>
    </visual>
    <inertial>
      <mass value="1e-5"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <!-- Optical frame (REP 103) -->
  <joint name="camera_optical_joint" type="fixed">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
    <parent link="camera_link"/>
    <child link="camera_link_optical"/>
  </joint>

  <link name="camera_link_optical"/>

  <transmission name="tran1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="motor1">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>

  <transmission name="tran2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="motor2">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>

</robot>
