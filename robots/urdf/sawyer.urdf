<?xml version="1.0"?>
<!-- Rethink Robotics Sawyer (7 DoF), written for virl from the numeric facts in KINEMATICS.md section 1.
     Primitive collision and visual shapes (capsules, cylinders, boxes) roughly follow the real links.
     Root frame `base` is the top of the stock pedestal, 0.92 m above the floor. -->
<robot name="sawyer">
  <material name="sawyer_red"><color rgba="0.72 0.09 0.09 1"/></material>
  <material name="dark_grey"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="steel"><color rgba="0.6 0.6 0.62 1"/></material>
  <link name="base">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="60.86"/>
      <inertia ixx="5" ixy="0" ixz="0" iyy="5" iyz="0" izz="2"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 -0.29" rpy="0 0 0"/>
      <geometry><cylinder radius="0.18" length="0.62"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.02 0 -0.29" rpy="0 0 0"/>
      <geometry><cylinder radius="0.18" length="0.62"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.325 0 -0.38" rpy="0 0 0"/>
      <geometry><box size="0.22 0.4 0.53"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.325 0 -0.38" rpy="0 0 0"/>
      <geometry><box size="0.22 0.4 0.53"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.1225 0 -0.758" rpy="0 0 0"/>
      <geometry><box size="0.77 0.7 0.31"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.1225 0 -0.758" rpy="0 0 0"/>
      <geometry><box size="0.77 0.7 0.31"/></geometry>
    </collision>
  </link>
  <joint name="pedestal_to_arm" type="fixed">
    <parent link="base"/>
    <child link="right_arm_base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_arm_base_link">
    <inertial>
      <origin xyz="-0.0006241 -2.8025e-05 0.065404" rpy="0 0 0"/>
      <mass value="2.0687"/>
      <inertia ixx="0.0067599" ixy="-4.2024e-05" ixz="-6.1904e-07" iyy="0.0067877" iyz="1.5888e-05" izz="0.0074031"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.08"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="right_j0" type="revolute">
    <parent link="right_arm_base_link"/>
    <child link="right_l0"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0503" upper="3.0503" velocity="1.74" effort="80"/>
  </joint>
  <link name="right_l0">
    <inertial>
      <origin xyz="0.024366 0.010969 0.14363" rpy="0 0 0"/>
      <mass value="5.3213"/>
      <inertia ixx="0.053314" ixy="0.0047093" ixz="0.011734" iyy="0.057902" iyz="0.0080179" izz="0.023659"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1185" rpy="0 0 0"/>
      <geometry><capsule radius="0.075" length="0.237"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1185" rpy="0 0 0"/>
      <geometry><capsule radius="0.075" length="0.237"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.0405 0.025 0.237" rpy="0 1.570796327 0.5530314442"/>
      <geometry><capsule radius="0.075" length="0.09518928511"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0.0405 0.025 0.237" rpy="0 1.570796327 0.5530314442"/>
      <geometry><capsule radius="0.075" length="0.09518928511"/></geometry>
    </collision>
  </link>
  <joint name="right_j1" type="revolute">
    <parent link="right_l0"/>
    <child link="right_l1"/>
    <origin xyz="0.081 0.05 0.237" rpy="-1.570796327 1.570796327 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.8095" upper="2.2736" velocity="1.328" effort="80"/>
  </joint>
  <link name="right_l1">
    <inertial>
      <origin xyz="-0.0030849 -0.026811 0.092521" rpy="0 0 0"/>
      <mass value="4.505"/>
      <inertia ixx="0.022398" ixy="-0.00023986" ixz="-0.00029362" iyy="0.014613" iyz="-0.0060875" izz="0.017295"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07125" rpy="0 0 0"/>
      <geometry><capsule radius="0.065" length="0.1425"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07125" rpy="0 0 0"/>
      <geometry><capsule radius="0.065" length="0.1425"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.07 0.1425" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.065" length="0.14"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 -0.07 0.1425" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.065" length="0.14"/></geometry>
    </collision>
  </link>
  <joint name="right_j2" type="revolute">
    <parent link="right_l1"/>
    <child link="right_l2"/>
    <origin xyz="0 -0.14 0.1425" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0426" upper="3.0426" velocity="1.957" effort="40"/>
  </joint>
  <link name="right_l2">
    <inertial>
      <origin xyz="-0.00016044 -0.014967 0.13582" rpy="0 0 0"/>
      <mass value="1.745"/>
      <inertia ixx="0.025506" ixy="4.4101e-06" ixz="1.4955e-05" iyy="0.0253" iyz="-0.0033204" izz="0.0034179"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><capsule radius="0.055" length="0.26"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><capsule radius="0.055" length="0.26"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.021 0.26" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.055" length="0.042"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 -0.021 0.26" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.055" length="0.042"/></geometry>
    </collision>
  </link>
  <joint name="right_j3" type="revolute">
    <parent link="right_l2"/>
    <child link="right_l3"/>
    <origin xyz="0 -0.042 0.26" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0439" upper="3.0439" velocity="1.957" effort="40"/>
  </joint>
  <link name="right_l3">
    <inertial>
      <origin xyz="-0.0048135 -0.0281 -0.084154" rpy="0 0 0"/>
      <mass value="2.5097"/>
      <inertia ixx="0.01016" ixy="-9.7452e-06" ixz="0.00026624" iyy="0.0065685" iyz="0.0030316" izz="0.0069078"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06325" rpy="0 3.141592654 0"/>
      <geometry><capsule radius="0.05" length="0.1265"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06325" rpy="0 3.141592654 0"/>
      <geometry><capsule radius="0.05" length="0.1265"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.0625 -0.1265" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.05" length="0.125"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0625 -0.1265" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.05" length="0.125"/></geometry>
    </collision>
  </link>
  <joint name="right_j4" type="revolute">
    <parent link="right_l3"/>
    <child link="right_l4"/>
    <origin xyz="0 -0.125 -0.1265" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" velocity="3.485" effort="9"/>
  </joint>
  <link name="right_l4">
    <inertial>
      <origin xyz="-0.0018844 0.0069001 0.1341" rpy="0 0 0"/>
      <mass value="1.1136"/>
      <inertia ixx="0.013557" ixy="1.8109e-05" ixz="0.00013523" iyy="0.013555" iyz="0.0010561" izz="0.0013658"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1375" rpy="0 0 0"/>
      <geometry><capsule radius="0.045" length="0.275"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1375" rpy="0 0 0"/>
      <geometry><capsule radius="0.045" length="0.275"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.0155 0.275" rpy="0 1.570796327 1.570796327"/>
      <geometry><capsule radius="0.045" length="0.031"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0.0155 0.275" rpy="0 1.570796327 1.570796327"/>
      <geometry><capsule radius="0.045" length="0.031"/></geometry>
    </collision>
  </link>
  <joint name="right_j5" type="revolute">
    <parent link="right_l4"/>
    <child link="right_l5"/>
    <origin xyz="0 0.031 0.275" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" velocity="3.485" effort="9"/>
  </joint>
  <link name="right_l5">
    <inertial>
      <origin xyz="0.0061133 -0.023697 0.076416" rpy="0 0 0"/>
      <mass value="1.5625"/>
      <inertia ixx="0.0047328" ixy="0.00011526" ixz="4.6269e-05" iyy="0.0029676" iyz="-0.0011557" izz="0.0031762"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05265" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.1053"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05265" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.1053"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.055 0.1053" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.04" length="0.11"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 -0.055 0.1053" rpy="0 1.570796327 -1.570796327"/>
      <geometry><capsule radius="0.04" length="0.11"/></geometry>
    </collision>
  </link>
  <joint name="right_j6" type="revolute">
    <parent link="right_l5"/>
    <child link="right_l6"/>
    <origin xyz="0 -0.11 0.1053" rpy="-1.570796327 -0.17453 3.1416"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.7124" upper="4.7124" velocity="4.545" effort="9"/>
  </joint>
  <link name="right_l6">
    <inertial>
      <origin xyz="-8.0726e-06 0.0085838 -0.0049566" rpy="0 0 0"/>
      <mass value="0.3292"/>
      <inertia ixx="0.00031105" ixy="1.4771e-06" ixz="-3.7074e-07" iyy="0.00021549" iyz="-8.4533e-06" izz="0.00035976"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.045"/></geometry>
      <material name="sawyer_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.045"/></geometry>
    </collision>
  </link>
  <joint name="right_hand" type="fixed">
    <parent link="right_l6"/>
    <child link="right_hand"/>
    <origin xyz="0 0 0.0245" rpy="0 0 1.570796327"/>
  </joint>
  <link name="right_hand">
  </link>
  <joint name="right_gripper_mount" type="fixed">
    <parent link="right_hand"/>
    <child link="right_gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_gripper">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.04"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.05 0.15 0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.05 0.15 0.03"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.062 0.095" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0.062 0.095" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.062 0.095" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 -0.062 0.095" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_tcp" type="fixed">
    <parent link="right_gripper"/>
    <child link="right_tcp"/>
    <origin xyz="0 0 0.109" rpy="0 0 0"/>
  </joint>
  <link name="right_tcp">
  </link>
</robot>
