<?xml version="1.0"?>
<!-- 7-DoF Barrett WAM written from its standard DH parameters (Barrett manual):
     a = (0, 0, 0.045, -0.045, 0, 0, 0), alpha = (-pi/2, pi/2, -pi/2, pi/2, -pi/2, pi/2, 0),
     d = (0, 0, 0.55, 0, 0.3, 0, 0.06); first joint 0.346 m above the mount.
     Link k's frame is DH frame k-1 turned by joint k, so joint k+1 sits at (a_k, 0, d_k) rotated
     by alpha_k about x. Primitive shapes only; masses follow the published link masses roughly.
     A straight 0.15 m tool (radius 0.02 m) continues the flange z axis; tool_tip is its end. -->
<robot name="wam7">
  <material name="grey"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="orange"><color rgba="0.95 0.45 0.1 1"/></material>
  <link name="wam_base">
    <inertial>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <mass value="9.97"/>
      <inertia ixx="0.0810893" ixy="0" ixz="0" iyy="0.0810893" iyz="0" izz="0.0664667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.24"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.24"/></geometry>
    </collision>
  </link>

  <link name="wam_link1">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="0.0428667" ixy="0" ixz="0" iyy="0.0428667" iyz="0" izz="0.0324"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.2"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.2"/></geometry>
    </collision>
  </link>

  <link name="wam_link2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.9"/>
      <inertia ixx="0.009984" ixy="0" ixz="0" iyy="0.009984" iyz="0" izz="0.009984"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>

  <link name="wam_link3">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0384113" ixy="0" ixz="0" iyy="0.0384113" iyz="0" izz="0.0018225"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.5"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0.0225 0 0.55" rpy="0 0 0"/>
      <geometry><box size="0.09 0.06 0.06"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.5"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0225 0 0.55" rpy="0 0 0"/>
      <geometry><box size="0.09 0.06 0.06"/></geometry>
    </collision>
  </link>

  <link name="wam_link4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.001452" ixy="0" ixz="0" iyy="0.001452" iyz="0" izz="0.001452"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>

  <link name="wam_link5">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00576333" ixy="0" ixz="0" iyy="0.00576333" iyz="0" izz="0.00104"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.22"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.22"/></geometry>
    </collision>
  </link>

  <link name="wam_link6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.42"/>
      <inertia ixx="0.0002688" ixy="0" ixz="0" iyy="0.0002688" iyz="0" izz="0.0002688"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>

  <link name="wam_link7">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="3.60208e-05" ixy="0" ixz="0" iyy="3.60208e-05" iyz="0" izz="4.2875e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
    </collision>
  </link>

  <link name="wam_flange">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="8e-06" ixy="0" ixz="0" iyy="8e-06" iyz="0" izz="8e-06"/>
    </inertial>

  </link>

  <link name="wam_tool">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000395" ixy="0" ixz="0" iyy="0.000395" iyz="0" izz="4e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.15"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.15"/></geometry>
    </collision>
  </link>

  <link name="wam_tool_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>

  </link>

  <joint name="wam_joint1" type="revolute">
    <parent link="wam_base"/>
    <child link="wam_link1"/>
    <origin xyz="0 0 0.346" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="150" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_joint2" type="revolute">
    <parent link="wam_link1"/>
    <child link="wam_link2"/>
    <origin xyz="0 0 0" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="120" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_joint3" type="revolute">
    <parent link="wam_link2"/>
    <child link="wam_link3"/>
    <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="60" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_joint4" type="revolute">
    <parent link="wam_link3"/>
    <child link="wam_link4"/>
    <origin xyz="0.045 0 0.55" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" effort="60" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_joint5" type="revolute">
    <parent link="wam_link4"/>
    <child link="wam_link5"/>
    <origin xyz="-0.045 0 0" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.76" upper="1.24" effort="20" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_joint6" type="revolute">
    <parent link="wam_link5"/>
    <child link="wam_link6"/>
    <origin xyz="0 0 0.3" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57" upper="1.57" effort="20" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_joint7" type="revolute">
    <parent link="wam_link6"/>
    <child link="wam_link7"/>
    <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="3.0"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <joint name="wam_flange_joint" type="fixed">
    <parent link="wam_link7"/>
    <child link="wam_flange"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>

  <joint name="wam_tool_joint" type="fixed">
    <parent link="wam_flange"/>
    <child link="wam_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <joint name="wam_tool_tip_joint" type="fixed">
    <parent link="wam_tool"/>
    <child link="wam_tool_tip"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
  </joint>

</robot>
