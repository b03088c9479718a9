<?xml version="1.0"?>
<!-- sawyer in standard URDF geometry (each capsule as a cylinder and two spheres), written by `virl robots` (its export-standard option) from robots/urdf/sawyer.urdf (built-in). -->
<robot name="sawyer">
  <link name="base">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 -0 0"/>
      <mass value="60.86"/>
      <inertia ixx="5" ixy="0" ixz="0" iyy="5" iyz="0" izz="2"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 -0.29" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.18" length="0.62"/>
      </geometry>
      <material name="base_0">
        <color rgba="0.2 0.2 0.22 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.325 0 -0.38" rpy="0 -0 0"/>
      <geometry>
        <box size="0.22 0.4 0.53"/>
      </geometry>
      <material name="base_1">
        <color rgba="0.2 0.2 0.22 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.1225 0 -0.758" rpy="0 -0 0"/>
      <geometry>
        <box size="0.77 0.7 0.31"/>
      </geometry>
      <material name="base_2">
        <color rgba="0.2 0.2 0.22 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="-0.02 0 -0.29" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.18" length="0.62"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.325 0 -0.38" rpy="0 -0 0"/>
      <geometry>
        <box size="0.22 0.4 0.53"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1225 0 -0.758" rpy="0 -0 0"/>
      <geometry>
        <box size="0.77 0.7 0.31"/>
      </geometry>
    </collision>
  </link>
  <link name="right_arm_base_link">
    <inertial>
      <origin xyz="-0.0006241 -0.000028025 0.065404" rpy="0 -0 0"/>
      <mass value="2.0687"/>
      <inertia ixx="0.0067599" ixy="-0.000042024" ixz="-0.00000061904" iyy="0.0067877" iyz="0.000015888" izz="0.0074031"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.09" length="0.08"/>
      </geometry>
      <material name="right_arm_base_link_0">
        <color rgba="0.2 0.2 0.22 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.04" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.09" length="0.08"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l0">
    <inertial>
      <origin xyz="0.024366 0.010969 0.14363" rpy="0 -0 0"/>
      <mass value="5.3213"/>
      <inertia ixx="0.053314" ixy="0.0047093" ixz="0.011734" iyy="0.057902" iyz="0.0080179" izz="0.023659"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1185" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.237"/>
      </geometry>
      <material name="right_l0_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.237" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
      <material name="right_l0_1">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
      <material name="right_l0_2">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.0405 0.025 0.237" rpy="-0.5530314442 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.09518928511"/>
      </geometry>
      <material name="right_l0_3">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.08099999999821371 0.050000000001658135 0.23699999999023816" rpy="-0.5530314442 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
      <material name="right_l0_4">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.0000000000017862933354706456 -0.0000000000016581319650654791 0.23700000000976182" rpy="-0.5530314442 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
      <material name="right_l0_5">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.1185" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.237"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.237" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0405 0.025 0.237" rpy="-0.5530314442 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.09518928511"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.08099999999821371 0.050000000001658135 0.23699999999023816" rpy="-0.5530314442 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0000000000017862933354706456 -0.0000000000016581319650654791 0.23700000000976182" rpy="-0.5530314442 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l1">
    <inertial>
      <origin xyz="-0.0030849 -0.026811 0.092521" rpy="0 -0 0"/>
      <mass value="4.505"/>
      <inertia ixx="0.022398" ixy="-0.00023986" ixz="-0.00029362" iyy="0.014613" iyz="-0.0060875" izz="0.017295"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07125" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.1425"/>
      </geometry>
      <material name="right_l1_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.1425" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="right_l1_1">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="right_l1_2">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 -0.07 0.1425" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.14"/>
      </geometry>
      <material name="right_l1_3">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.000000000014357244559892735 -0.14 0.14249999998564275" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="right_l1_4">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.000000000014357244559892735 0 0.14250000001435723" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="right_l1_5">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.07125" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.1425"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1425" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.07 0.1425" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.065" length="0.14"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.000000000014357244559892735 -0.14 0.14249999998564275" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.000000000014357244559892735 0 0.14250000001435723" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l2">
    <inertial>
      <origin xyz="-0.00016044 -0.014967 0.13582" rpy="0 -0 0"/>
      <mass value="1.745"/>
      <inertia ixx="0.025506" ixy="0.0000044101" ixz="0.000014955" iyy="0.0253" iyz="-0.0033204" izz="0.0034179"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.13" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.26"/>
      </geometry>
      <material name="right_l2_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.26" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="right_l2_1">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="right_l2_2">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 -0.021 0.26" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.042"/>
      </geometry>
      <material name="right_l2_3">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.000000000004307174408801906 -0.041999999999999996 0.25999999999569284" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="right_l2_4">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.000000000004307174408801906 -0.000000000000000003469446951953614 0.2600000000043072" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="right_l2_5">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.13" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.26"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.26" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.021 0.26" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.042"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.000000000004307174408801906 -0.041999999999999996 0.25999999999569284" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.000000000004307174408801906 -0.000000000000000003469446951953614 0.2600000000043072" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l3">
    <inertial>
      <origin xyz="-0.0048135 -0.0281 -0.084154" rpy="0 -0 0"/>
      <mass value="2.5097"/>
      <inertia ixx="0.01016" ixy="-0.0000097452" ixz="0.00026624" iyy="0.0065685" iyz="0.0030316" izz="0.0069078"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06325" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <cylinder radius="0.05" length="0.1265"/>
      </geometry>
      <material name="right_l3_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.00000000002594558370718939 0 -0.1265" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="right_l3_1">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.00000000002594558370718939 0 0" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="right_l3_2">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 -0.0625 -0.1265" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.125"/>
      </geometry>
      <material name="right_l3_3">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.000000000012818971578676397 -0.125 -0.12650000001281897" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="right_l3_4">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.000000000012818971578676397 0 -0.12649999998718103" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="right_l3_5">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06325" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <cylinder radius="0.05" length="0.1265"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.00000000002594558370718939 0 -0.1265" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.00000000002594558370718939 0 0" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.0625 -0.1265" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.125"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.000000000012818971578676397 -0.125 -0.12650000001281897" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.000000000012818971578676397 0 -0.12649999998718103" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l4">
    <inertial>
      <origin xyz="-0.0018844 0.0069001 0.1341" rpy="0 -0 0"/>
      <mass value="1.1136"/>
      <inertia ixx="0.013557" ixy="0.000018109" ixz="0.00013523" iyy="0.013555" iyz="0.0010561" izz="0.0013658"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1375" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.275"/>
      </geometry>
      <material name="right_l4_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.275" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="right_l4_1">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="right_l4_2">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.0155 0.275" rpy="-1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.031"/>
      </geometry>
      <material name="right_l4_3">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.000000000003179105416417638 0.031 0.2749999999968209" rpy="-1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="right_l4_4">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.000000000003179105416417638 0 0.27500000000317915" rpy="-1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="right_l4_5">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.1375" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.275"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.275" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.0155 0.275" rpy="-1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.031"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.000000000003179105416417638 0.031 0.2749999999968209" rpy="-1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.000000000003179105416417638 0 0.27500000000317915" rpy="-1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l5">
    <inertial>
      <origin xyz="0.0061133 -0.023697 0.076416" rpy="0 -0 0"/>
      <mass value="1.5625"/>
      <inertia ixx="0.0047328" ixy="0.00011526" ixz="0.000046269" iyy="0.0029676" iyz="-0.0011557" izz="0.0031762"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05265" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.1053"/>
      </geometry>
      <material name="right_l5_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.1053" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
      <material name="right_l5_1">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
      <material name="right_l5_2">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 -0.055 0.1053" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.11"/>
      </geometry>
      <material name="right_l5_3">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.000000000011280695128013107 -0.10999999999999999 0.1052999999887193" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
      <material name="right_l5_4">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.000000000011280695128013107 -0.000000000000000006938893903907228 0.1053000000112807" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
      <material name="right_l5_5">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.05265" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.1053"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1053" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.055 0.1053" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.11"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.000000000011280695128013107 -0.10999999999999999 0.1052999999887193" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.000000000011280695128013107 -0.000000000000000006938893903907228 0.1053000000112807" rpy="1.5707963270000003 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
    </collision>
  </link>
  <link name="right_l6">
    <inertial>
      <origin xyz="-0.0000080726 0.0085838 -0.0049566" rpy="0 -0 0"/>
      <mass value="0.3292"/>
      <inertia ixx="0.00031105" ixy="0.0000014771" ixz="-0.00000037074" iyy="0.00021549" iyz="-0.0000084533" izz="0.00035976"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.045"/>
      </geometry>
      <material name="right_l6_0">
        <color rgba="0.72 0.09 0.09 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.045"/>
      </geometry>
    </collision>
  </link>
  <link name="right_hand">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="right_gripper">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 -0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.04"/>
      </geometry>
      <material name="right_gripper_0">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 -0 0"/>
      <geometry>
        <box size="0.05 0.15 0.03"/>
      </geometry>
      <material name="right_gripper_1">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.062 0.095" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.05"/>
      </geometry>
      <material name="right_gripper_2">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 -0.062 0.095" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.05"/>
      </geometry>
      <material name="right_gripper_3">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.02" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.04"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 -0 0"/>
      <geometry>
        <box size="0.05 0.15 0.03"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.062 0.095" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.05"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.062 0.095" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.05"/>
      </geometry>
    </collision>
  </link>
  <link name="right_tcp">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="pedestal_to_arm" type="fixed">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="base"/>
    <child link="right_arm_base_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="right_j0" type="revolute">
    <origin xyz="0 0 0.08" rpy="0 -0 0"/>
    <parent link="right_arm_base_link"/>
    <child link="right_l0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0503" upper="3.0503" effort="80" velocity="1.74"/>
  </joint>
  <joint name="right_j1" type="revolute">
    <origin xyz="0.081 0.05 0.237" rpy="-1.5707963270000003 1.5707963267948966 0"/>
    <parent link="right_l0"/>
    <child link="right_l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.8095" upper="2.2736" effort="80" velocity="1.328"/>
  </joint>
  <joint name="right_j2" type="revolute">
    <origin xyz="0 -0.14 0.1425" rpy="1.5707963270000003 -0 0"/>
    <parent link="right_l1"/>
    <child link="right_l2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0426" upper="3.0426" effort="40" velocity="1.957"/>
  </joint>
  <joint name="right_j3" type="revolute">
    <origin xyz="0 -0.042 0.26" rpy="-1.5707963270000003 0 0"/>
    <parent link="right_l2"/>
    <child link="right_l3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0439" upper="3.0439" effort="40" velocity="1.957"/>
  </joint>
  <joint name="right_j4" type="revolute">
    <origin xyz="0 -0.125 -0.1265" rpy="1.5707963270000003 -0 0"/>
    <parent link="right_l3"/>
    <child link="right_l4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" effort="9" velocity="3.485"/>
  </joint>
  <joint name="right_j5" type="revolute">
    <origin xyz="0 0.031 0.275" rpy="-1.5707963270000003 0 0"/>
    <parent link="right_l4"/>
    <child link="right_l5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" effort="9" velocity="3.485"/>
  </joint>
  <joint name="right_j6" type="revolute">
    <origin xyz="0 -0.11 0.1053" rpy="-1.570796327 -0.17452999999999994 -3.1415853071795867"/>
    <parent link="right_l5"/>
    <child link="right_l6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.7124" upper="4.7124" effort="9" velocity="4.545"/>
  </joint>
  <joint name="right_hand" type="fixed">
    <origin xyz="0 0 0.0245" rpy="0 -0 1.5707963270000003"/>
    <parent link="right_l6"/>
    <child link="right_hand"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="right_gripper_mount" type="fixed">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="right_hand"/>
    <child link="right_gripper"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="right_tcp" type="fixed">
    <origin xyz="0 0 0.109" rpy="0 -0 0"/>
    <parent link="right_gripper"/>
    <child link="right_tcp"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
</robot>