<?xml version="1.0"?>
<!--
  Reference 4-DOF SCARA arm (joints R R P R), frames following the seed's DH table:
  base column d0 = 1.0 m, a1 = a2 = 0.5 m, alpha2 = pi (the quill axis points down).
  End-effector pose [x, y, z, phi] = [a1 c1 + a2 c12, a1 s1 + a2 s12, d0 - d3, th1 + th2 - th4].
  Inertias: solid cuboid and solid cylinder formulas about the centre of mass
  (Siciliano et al. 2009, sec. 7.2); see robots/scara/README.md for every number.
  Motor data per joint lives in the <transmission> blocks at the end: gear ratio
  (mechanicalReduction), rotor inertia I_m [kg m^2] and motor-side viscous friction
  f_m [N m s/rad]. The loader sets armature = k_r^2 I_m and F_v = k_r^2 f_m.
-->
<robot name="scara">
  <material name="grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="orange"><color rgba="0.95 0.50 0.10 1.0"/></material>
  <material name="blue"><color rgba="0.15 0.35 0.75 1.0"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1.0"/></material>

  <!-- Fixed base: a column of height d0 = 1.0 m. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="50.0"/>
      <!-- solid cylinder r = 0.1 m, h = 1.0 m -->
      <inertia ixx="4.2917" ixy="0" ixz="0" iyy="4.2917" iyz="0" izz="0.25"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.45"/>
      <geometry><cylinder radius="0.1" length="0.9"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><box size="0.4 0.4 0.04"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <!-- Link 1: uniform cuboid 0.5 x 0.12 x 0.10 m, 25 kg, centre of mass mid-link. -->
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="0.0508333333" ixy="0" ixz="0" iyy="0.5416666667" iyz="0" izz="0.5508333333"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.12 0.10"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.05"/>
      <geometry><cylinder radius="0.08" length="0.12"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="200" velocity="3.0"/>
  </joint>

  <!-- Motor 2 stator: solid cylinder r = 0.06 m, h = 0.12 m, 4 kg, on link 1 at joint 2. -->
  <link name="motor2">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0084" ixy="0" ixz="0" iyy="0.0084" iyz="0" izz="0.0072"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="motor2_mount" type="fixed">
    <parent link="link1"/>
    <child link="motor2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>

  <!-- Link 2: uniform cuboid 0.5 x 0.10 x 0.08 m, 15 kg, centre of mass mid-link. -->
  <link name="link2">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.0205" ixy="0" ixz="0" iyy="0.3205" iyz="0" izz="0.325"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0.09"/>
      <geometry><box size="0.5 0.10 0.08"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8797932658" upper="2.8797932658" effort="100" velocity="3.0"/>
  </joint>

  <!-- Motor 3 stator (ball screw): solid cylinder r = 0.04 m, h = 0.10 m, 2 kg, at the far end of link 2. -->
  <link name="motor3">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0024666667" ixy="0" ixz="0" iyy="0.0024666667" iyz="0" izz="0.0016"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.16"/>
      <geometry><cylinder radius="0.04" length="0.10"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="motor3_mount" type="fixed">
    <parent link="link2"/>
    <child link="motor3"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>

  <!-- Motor 4 stator: solid cylinder r = 0.035 m, h = 0.08 m, 1 kg, at the far end of link 2. -->
  <link name="motor4">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0008395833" ixy="0" ixz="0" iyy="0.0008395833" iyz="0" izz="0.0006125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25"/>
      <geometry><cylinder radius="0.035" length="0.08"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="motor4_mount" type="fixed">
    <parent link="link2"/>
    <child link="motor4"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>

  <!-- Quill (link 3): solid rod r = 0.02 m, 1.0 m long above its tip, 5 kg. Its frame sits at the
       tip with z pointing down (alpha2 = pi), so the rod's centre of mass is 0.5 m up: z = -0.5. -->
  <link name="link3">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="5.0"/>
      <inertia ixx="0.4171666667" ixy="0" ixz="0" iyy="0.4171666667" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5"/>
      <geometry><cylinder radius="0.02" length="1.0"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint3" type="prismatic">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.5 0 0" rpy="3.141592653589793 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.5" upper="1.05" effort="300" velocity="1.0"/>
  </joint>

  <!-- Flange (link 4): solid disc r = 0.04 m, h = 0.02 m, 1 kg, below the quill tip. -->
  <link name="flange">
    <inertial>
      <origin xyz="0 0 0.01"/>
      <mass value="1.0"/>
      <inertia ixx="0.0004333333" ixy="0" ixz="0" iyy="0.0004333333" iyz="0" izz="0.0008"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0.03 0 0.025"/>
      <geometry><box size="0.04 0.01 0.01"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2831853072" upper="6.2831853072" effort="20" velocity="6.0"/>
  </joint>

  <!-- Motors. k_r: gear ratio [-] (joint 3: ball screw of lead 0.02 m, k_r = 2 pi / 0.02 rad/m);
       rotorInertia: I_m [kg m^2]; viscousFriction: f_m [N m s/rad], motor side. -->
  <transmission name="transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1">
      <mechanicalReduction>100</mechanicalReduction>
      <rotorInertia>1.0e-3</rotorInertia>
      <viscousFriction>1.0e-4</viscousFriction>
    </actuator>
  </transmission>
  <transmission name="transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2">
      <mechanicalReduction>80</mechanicalReduction>
      <rotorInertia>5.0e-4</rotorInertia>
      <viscousFriction>1.0e-4</viscousFriction>
    </actuator>
  </transmission>
  <transmission name="transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3">
      <mechanicalReduction>314.1592653589793</mechanicalReduction>
      <rotorInertia>2.0e-5</rotorInertia>
      <viscousFriction>1.0e-5</viscousFriction>
    </actuator>
  </transmission>
  <transmission name="transmission4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint4"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor4">
      <mechanicalReduction>50</mechanicalReduction>
      <rotorInertia>5.0e-4</rotorInertia>
      <viscousFriction>1.0e-4</viscousFriction>
    </actuator>
  </transmission>
</robot>
