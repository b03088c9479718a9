<?xml version="1.0"?>
<!-- lbr_iisy in standard URDF geometry (each capsule as a cylinder and two spheres), written by `virl robots` (its export-standard option) from robots/urdf/lbr_iisy.urdf (built-in). -->
<robot name="lbr_iisy">
  <link name="mount">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 -0 0"/>
      <mass value="40"/>
      <inertia ixx="2" ixy="0" ixz="0" iyy="2" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.39" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.1" length="0.78"/>
      </geometry>
      <material name="mount_0">
        <color rgba="0.2 0.2 0.22 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.79" rpy="0 -0 0"/>
      <geometry>
        <box size="0.45 0.45 0.02"/>
      </geometry>
      <material name="mount_1">
        <color rgba="0.2 0.2 0.22 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.39" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.1" length="0.78"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.79" rpy="0 -0 0"/>
      <geometry>
        <box size="0.45 0.45 0.02"/>
      </geometry>
    </collision>
  </link>
  <link name="base_link">
    <inertial>
      <origin xyz="-0.010469 0 0.065271" rpy="0 -0 0"/>
      <mass value="3.6832"/>
      <inertia ixx="0.0108203" ixy="-0.00000124544" ixz="-0.000023295" iyy="0.01403" iyz="0.000000993697" izz="0.0127497"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0632" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.085" length="0.1264"/>
      </geometry>
      <material name="base_link_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.0632" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.085" length="0.1264"/>
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="-0.000192 0.02407 -0.071063" rpy="0 -0 0"/>
      <mass value="3.2492"/>
      <inertia ixx="0.00974694" ixy="-0.00000108707" ixz="-0.0000389813" iyy="0.00674134" iyz="0.0013871" izz="0.00763572"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0443" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.0886"/>
      </geometry>
      <material name="link_1_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0.0443" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.0886"/>
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.151062 -0.000676 -0.034994" rpy="0 -0 0"/>
      <mass value="3.212"/>
      <inertia ixx="0.00423302" ixy="-0.0000285787" ixz="-0.00000476697" iyy="0.05217" iyz="-0.00000197871" izz="0.05344"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.3"/>
      </geometry>
      <material name="link_2_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.3 0 -0.00000000003076552901326579" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.06"/>
      </geometry>
      <material name="link_2_1">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.00000000003076552901326579" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.06"/>
      </geometry>
      <material name="link_2_2">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.3"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.3 0 -0.00000000003076552901326579" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.06"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.00000000003076552901326579" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <sphere radius="0.06"/>
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.029425 0.000254 0.058671" rpy="0 -0 0"/>
      <mass value="3.471"/>
      <inertia ixx="0.00662205" ixy="0.0000719068" ixz="-0.00213345" iyy="0.0133989" iyz="-0.00000434105" izz="0.010424"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="link_3_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0.000106 0.038204 -0.081349" rpy="0 -0 0"/>
      <mass value="2.0138"/>
      <inertia ixx="0.00957663" ixy="0.0000242749" ixz="0.00000913857" iyy="0.0081816" iyz="0.00252725" izz="0.00356077"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <cylinder radius="0.05" length="0.25"/>
      </geometry>
      <material name="link_4_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.00000000005127585712883279 0 -0.3" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="link_4_1">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.00000000005127585712883279 0 -0.04999999999999999" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="link_4_2">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.175" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <cylinder radius="0.05" length="0.25"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.00000000005127585712883279 0 -0.3" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.00000000005127585712883279 0 -0.04999999999999999" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0.022395 0 -0.031642" rpy="0 -0 0"/>
      <mass value="1.4418"/>
      <inertia ixx="0.00146557" ixy="-0.0000329734" ixz="0.00020255" iyy="0.00257977" iyz="-0.00000167322" izz="0.00231767"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="link_5_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="-0.000879 0.010058 -0.03969" rpy="0 -0 0"/>
      <mass value="0.725"/>
      <inertia ixx="0.00132516" ixy="-0.00000592157" ixz="-0.0000107605" iyy="0.000898397" iyz="0.000125818" izz="0.00127244"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <cylinder radius="0.045" length="0.1"/>
      </geometry>
      <material name="link_6_0">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="-0.000000000020510342851533116 0 -0.14" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="link_6_1">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.000000000020510342851533116 0 -0.039999999999999994" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="link_6_2">
        <color rgba="0.93 0.93 0.9 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.09" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <cylinder radius="0.045" length="0.1"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.000000000020510342851533116 0 -0.14" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.000000000020510342851533116 0 -0.039999999999999994" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
  </link>
  <link name="flange">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="gripper">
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
      <material name="gripper_0">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 -0 0"/>
      <geometry>
        <box size="0.05 0.15 0.03"/>
      </geometry>
      <material name="gripper_1">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.062 0.1" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.06"/>
      </geometry>
      <material name="gripper_2">
        <color rgba="0.6 0.6 0.62 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 -0.062 0.1" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.06"/>
      </geometry>
      <material name="gripper_3">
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
      <origin xyz="0 0.062 0.1" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.06"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.062 0.1" rpy="0 -0 0"/>
      <geometry>
        <box size="0.02 0.012 0.06"/>
      </geometry>
    </collision>
  </link>
  <link name="tcp">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="mount_to_base" type="fixed">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="mount"/>
    <child link="base_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.1264" rpy="0 -0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2288591" upper="3.2288591" effort="74.93" velocity="3.490656"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0 0 0.0886" rpy="-1.5707963270000003 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.0142573" upper="0.8726646" effort="74.47" velocity="3.490656"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0.3 0 0" rpy="0 0 -1.5707963270000003"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179939" upper="2.6179939" effort="43.39" velocity="3.490656"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963270000003 -0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" effort="14.77" velocity="5.235988"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0 0 -0.3" rpy="-1.5707963270000003 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198622" upper="1.9198622" effort="13.19" velocity="5.235988"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963270000003 -0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.8397244" upper="3.8397244" effort="4.83" velocity="6.98131"/>
  </joint>
  <joint name="flange" type="fixed">
    <origin xyz="0 0 -0.1605" rpy="0 1.5707963267948966 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="tool0" type="fixed">
    <origin xyz="0 0 -0.1605" rpy="3.141592653589793 -0.0000000004102068570306623 3.141592653589793"/>
    <parent link="link_6"/>
    <child link="tool0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="gripper_mount" type="fixed">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="tool0"/>
    <child link="gripper"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="tcp" type="fixed">
    <origin xyz="0 0 0.12" rpy="0 -0 0"/>
    <parent link="gripper"/>
    <child link="tcp"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
</robot>