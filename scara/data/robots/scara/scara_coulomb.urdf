<?xml version='1.0' encoding='utf-8'?>
<!-- Generated, do not edit: the reference SCARA (scara.urdf) with Coulomb friction on its
     joints, the plant of the demanding scenario (scenarios/fast_cycle.toml). Made by
     scara.urdf.write_coulomb_variant(out): write_variant(out, coulomb=COULOMB_VARIANT) with
     scara.data.COULOMB_VARIANT [N m, N m, N, N m], about 3 % of each effort limit;
     tests/test_plant.py checks that this file is what it writes. The controllers' model never
     knows Coulomb friction (scara.control.Controller.friction_model). -->
<robot name="scara">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0 0.0 0.5" rpy="0.0 -0.0 0.0"/>
      <mass value="50.0"/>
      <inertia ixx="4.2917" ixy="0.0" ixz="0.0" iyy="4.2917" iyz="0.0" izz="0.25"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.1" length="0.9"/>
      </geometry>
      <origin xyz="0.0 0.0 0.45" rpy="0.0 -0.0 0.0"/>
      <material name="grey"/>
    </visual>
    <visual>
      <geometry>
        <box size="0.4 0.4 0.04"/>
      </geometry>
      <origin xyz="0.0 0.0 0.02" rpy="0.0 -0.0 0.0"/>
      <material name="dark"/>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="25.0"/>
      <inertia ixx="0.0508333333" ixy="0.0" ixz="0.0" iyy="0.5416666667" iyz="0.0" izz="0.5508333333"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.5 0.12 0.1"/>
      </geometry>
      <origin xyz="0.25 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="orange"/>
    </visual>
    <visual>
      <geometry>
        <cylinder radius="0.08" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.05" rpy="0.0 -0.0 0.0"/>
      <material name="dark"/>
    </visual>
  </link>
  <link name="motor2">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0084" ixy="0.0" ixz="0.0" iyy="0.0084" iyz="0.0" izz="0.0072"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.02" rpy="0.0 -0.0 0.0"/>
      <material name="dark"/>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.25 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="15.0"/>
      <inertia ixx="0.0205" ixy="0.0" ixz="0.0" iyy="0.3205" iyz="0.0" izz="0.325"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.5 0.1 0.08"/>
      </geometry>
      <origin xyz="0.25 0.0 0.09" rpy="0.0 -0.0 0.0"/>
      <material name="blue"/>
    </visual>
  </link>
  <link name="motor3">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0024666667" ixy="0.0" ixz="0.0" iyy="0.0024666667" iyz="0.0" izz="0.0016"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.04" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.16" rpy="0.0 -0.0 0.0"/>
      <material name="dark"/>
    </visual>
  </link>
  <link name="motor4">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0008395833" ixy="0.0" ixz="0.0" iyy="0.0008395833" iyz="0.0" izz="0.0006125"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.035" length="0.08"/>
      </geometry>
      <origin xyz="0.0 0.0 0.25" rpy="0.0 -0.0 0.0"/>
      <material name="dark"/>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.0 -0.5" rpy="0.0 -0.0 0.0"/>
      <mass value="5.0"/>
      <inertia ixx="0.4171666667" ixy="0.0" ixz="0.0" iyy="0.4171666667" iyz="0.0" izz="0.001"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.02" length="1.0"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.5" rpy="0.0 -0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="flange">
    <inertial>
      <origin xyz="0.0 0.0 0.01" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0004333333" ixy="0.0" ixz="0.0" iyy="0.0004333333" iyz="0.0" izz="0.0008"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.04" length="0.02"/>
      </geometry>
      <origin xyz="0.0 0.0 0.01" rpy="0.0 -0.0 0.0"/>
      <material name="orange"/>
    </visual>
    <visual>
      <geometry>
        <box size="0.04 0.01 0.01"/>
      </geometry>
      <origin xyz="0.03 0.0 0.025" rpy="0.0 -0.0 0.0"/>
      <material name="dark"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 1.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="200.0" velocity="3.0" lower="-2.9670597284" upper="2.9670597284"/>
    <dynamics friction="6.0"/>
  </joint>
  <joint name="motor2_mount" type="fixed">
    <parent link="link1"/>
    <child link="motor2"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="3.0" lower="-2.8797932658" upper="2.8797932658"/>
    <dynamics friction="3.0"/>
  </joint>
  <joint name="motor3_mount" type="fixed">
    <parent link="link2"/>
    <child link="motor3"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="motor4_mount" type="fixed">
    <parent link="link2"/>
    <child link="motor4"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="joint3" type="prismatic">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.5 0.0 0.0" rpy="3.141592653589793 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="300.0" velocity="1.0" lower="0.5" upper="1.05"/>
    <dynamics friction="10.0"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="flange"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="20.0" velocity="6.0" lower="-6.2831853072" upper="6.2831853072"/>
    <dynamics friction="0.6"/>
  </joint>
  <material name="grey">
    <color rgba="0.55 0.57 0.6 1.0"/>
  </material>
  <material name="orange">
    <color rgba="0.95 0.5 0.1 1.0"/>
  </material>
  <material name="blue">
    <color rgba="0.15 0.35 0.75 1.0"/>
  </material>
  <material name="dark">
    <color rgba="0.15 0.15 0.18 1.0"/>
  </material>
  <transmission name="transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="motor1">
      <mechanicalReduction>100</mechanicalReduction>
      <rotorInertia>1.0e-3</rotorInertia>
      <viscousFriction>1.0e-4</viscousFriction>
    </actuator>
  </transmission>
  <transmission name="transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="motor2">
      <mechanicalReduction>80</mechanicalReduction>
      <rotorInertia>5.0e-4</rotorInertia>
      <viscousFriction>1.0e-4</viscousFriction>
    </actuator>
  </transmission>
  <transmission name="transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="motor3">
      <mechanicalReduction>314.1592653589793</mechanicalReduction>
      <rotorInertia>2.0e-5</rotorInertia>
      <viscousFriction>1.0e-5</viscousFriction>
    </actuator>
  </transmission>
  <transmission name="transmission4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint4">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="motor4">
      <mechanicalReduction>50</mechanicalReduction>
      <rotorInertia>5.0e-4</rotorInertia>
      <viscousFriction>1.0e-4</viscousFriction>
    </actuator>
  </transmission>
</robot>
