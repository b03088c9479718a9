<?xml version="1.0"?>
<!-- KUKA LBR iisy 3 R760 (6 DoF), written for virl from the numeric facts in KINEMATICS.md section 2.
     Primitive collision and visual shapes roughly follow the real links. Principal inertias are
     rotated into the link frame. The root `mount` is a 0.80 m column; `base_link` (ROBROOT) is on top. -->
<robot name="lbr_iisy">
  <material name="iisy_white"><color rgba="0.93 0.93 0.9 1"/></material>
  <material name="dark_grey"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="steel"><color rgba="0.6 0.6 0.62 1"/></material>
  <link name="mount">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="2" ixy="0" ixz="0" iyy="2" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.39" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.78"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.39" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.78"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.79" rpy="0 0 0"/>
      <geometry><box size="0.45 0.45 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.79" rpy="0 0 0"/>
      <geometry><box size="0.45 0.45 0.02"/></geometry>
    </collision>
  </link>
  <joint name="mount_to_base" type="fixed">
    <parent link="mount"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="-0.010469 0 0.065271" rpy="0 0 0"/>
      <mass value="3.6832"/>
      <inertia ixx="0.0108203" ixy="-1.24544e-06" ixz="-2.3295e-05" iyy="0.01403" iyz="9.93697e-07" izz="0.0127497"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0632" rpy="0 0 0"/>
      <geometry><cylinder radius="0.085" length="0.1264"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0632" rpy="0 0 0"/>
      <geometry><cylinder radius="0.085" length="0.1264"/></geometry>
    </collision>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.1264" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2288591" upper="3.2288591" velocity="3.490656" effort="74.93"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="-0.000192 0.02407 -0.071063" rpy="0 0 0"/>
      <mass value="3.2492"/>
      <inertia ixx="0.00974694" ixy="-1.08707e-06" ixz="-3.89813e-05" iyy="0.00674134" iyz="0.0013871" izz="0.00763572"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0443" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.0886"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0443" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.0886"/></geometry>
    </collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.0886" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.0142573" upper="0.8726646" velocity="3.490656" effort="74.47"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.151062 -0.000676 -0.034994" rpy="0 0 0"/>
      <mass value="3.212"/>
      <inertia ixx="0.00423302" ixy="-2.85787e-05" ixz="-4.76697e-06" iyy="0.05217" iyz="-1.97871e-06" izz="0.05344"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.570796327 0"/>
      <geometry><capsule radius="0.06" length="0.3"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0.15 0 0" rpy="0 1.570796327 0"/>
      <geometry><capsule radius="0.06" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.3 0 0" rpy="0 0 -1.570796327"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179939" upper="2.6179939" velocity="3.490656" effort="43.39"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.029425 0.000254 0.058671" rpy="0 0 0"/>
      <mass value="3.471"/>
      <inertia ixx="0.00662205" ixy="7.19068e-05" ixz="-0.00213345" iyy="0.0133989" iyz="-4.34105e-06" izz="0.010424"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.065"/></geometry>
    </collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" velocity="5.235988" effort="14.77"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.000106 0.038204 -0.081349" rpy="0 0 0"/>
      <mass value="2.0138"/>
      <inertia ixx="0.00957663" ixy="2.42749e-05" ixz="9.13857e-06" iyy="0.0081816" iyz="0.00252725" izz="0.00356077"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 3.141592654 0"/>
      <geometry><capsule radius="0.05" length="0.25"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.175" rpy="0 3.141592654 0"/>
      <geometry><capsule radius="0.05" length="0.25"/></geometry>
    </collision>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 -0.3" rpy="-1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198622" upper="1.9198622" velocity="5.235988" effort="13.19"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.022395 0 -0.031642" rpy="0 0 0"/>
      <mass value="1.4418"/>
      <inertia ixx="0.00146557" ixy="-3.29734e-05" ixz="0.00020255" iyy="0.00257977" iyz="-1.67322e-06" izz="0.00231767"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.8397244" upper="3.8397244" velocity="6.98131" effort="4.83"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="-0.000879 0.010058 -0.03969" rpy="0 0 0"/>
      <mass value="0.725"/>
      <inertia ixx="0.00132516" ixy="-5.92157e-06" ixz="-1.07605e-05" iyy="0.000898397" iyz="0.000125818" izz="0.00127244"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 3.141592654 0"/>
      <geometry><capsule radius="0.045" length="0.1"/></geometry>
      <material name="iisy_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.09" rpy="0 3.141592654 0"/>
      <geometry><capsule radius="0.045" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 -0.1605" rpy="0 1.570796327 0"/>
  </joint>
  <link name="flange">
  </link>
  <joint name="tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 -0.1605" rpy="0 3.141592654 0"/>
  </joint>
  <link name="tool0">
  </link>
  <joint name="gripper_mount" type="fixed">
    <parent link="tool0"/>
    <child link="gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper">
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
      <origin xyz="0 0.062 0.1" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.06"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0.062 0.1" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.06"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.062 0.1" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.06"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 -0.062 0.1" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.06"/></geometry>
    </collision>
  </link>
  <joint name="tcp" type="fixed">
    <parent link="gripper"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <link name="tcp">
  </link>
</robot>
