<?xml version="1.0"?>
<!-- human_arm in standard URDF geometry (each capsule as a cylinder and two spheres), written by `virl robots` (its export-standard option) from robots/urdf/human_arm.urdf (built-in). -->
<robot name="human_arm">
  <link name="human_base">
    <inertial>
      <origin xyz="0 0 0.9625" rpy="0 -0 0"/>
      <mass value="71.25"/>
      <inertia ixx="1.914062" ixy="0" ixz="0" iyy="1.914062" iyz="0" izz="0.191406"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.0875 0.46375" rpy="0 -0 0"/>
      <geometry>
        <box size="0.1225 0.1225 0.9275"/>
      </geometry>
      <material name="human_base_0">
        <color rgba="0.2 0.2 0.3 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.0875 0.46375" rpy="0 -0 0"/>
      <geometry>
        <box size="0.1225 0.1225 0.9275"/>
      </geometry>
      <material name="human_base_1">
        <color rgba="0.2 0.2 0.3 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 1.197" rpy="0 -0 0"/>
      <geometry>
        <box size="0.21 0.315 0.539"/>
      </geometry>
      <material name="human_base_2">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 1.5225" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.0525" length="0.07"/>
      </geometry>
      <material name="human_base_3">
        <color rgba="0.87 0.72 0.6 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0.0175 0 1.63625" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.105"/>
      </geometry>
      <material name="human_base_4">
        <color rgba="0.87 0.72 0.6 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.226625 1.141" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.581"/>
      </geometry>
      <material name="human_base_5">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.226625 1.4315" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
      <material name="human_base_6">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0.226625 0.8505" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
      <material name="human_base_7">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 -0.0875 0.46375" rpy="0 -0 0"/>
      <geometry>
        <box size="0.1225 0.1225 0.9275"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.0875 0.46375" rpy="0 -0 0"/>
      <geometry>
        <box size="0.1225 0.1225 0.9275"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 1.197" rpy="0 -0 0"/>
      <geometry>
        <box size="0.21 0.315 0.539"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 1.5225" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.0525" length="0.07"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0175 0 1.63625" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.105"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.226625 1.141" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.581"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.226625 1.4315" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.226625 0.8505" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
    </collision>
  </link>
  <link name="r_shoulder_flex_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
  </link>
  <link name="r_shoulder_abd_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
  </link>
  <link name="r_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.141918" rpy="0 -0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.023069" ixy="0" ixz="0" iyy="0.023069" iyz="0" izz="0.002126"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.16275" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.3255"/>
      </geometry>
      <material name="r_upper_arm_0">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="r_upper_arm_1">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.3255" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <material name="r_upper_arm_2">
        <color rgba="0.25 0.4 0.65 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.16275" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.3255"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.3255" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
    </collision>
  </link>
  <link name="r_elbow_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
  </link>
  <link name="r_forearm">
    <inertial>
      <origin xyz="0 0 -0.109865" rpy="0 -0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.007192" ixy="0" ixz="0" iyy="0.007192" iyz="0" izz="0.000735"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12775" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.2555"/>
      </geometry>
      <material name="r_forearm_0">
        <color rgba="0.87 0.72 0.6 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
      <material name="r_forearm_1">
        <color rgba="0.87 0.72 0.6 1"/>
      </material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.2555" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
      <material name="r_forearm_2">
        <color rgba="0.87 0.72 0.6 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12775" rpy="0 -0 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.2555"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.2555" rpy="0 -0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
    </collision>
  </link>
  <link name="r_wrist_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
  </link>
  <link name="r_hand">
    <inertial>
      <origin xyz="0 0 -0.095634" rpy="0 -0 0"/>
      <mass value="0.45"/>
      <inertia ixx="0.001418" ixy="0" ixz="0" iyy="0.001418" iyz="0" izz="0.000202"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0945" rpy="0 -0 0"/>
      <geometry>
        <box size="0.0875 0.03 0.189"/>
      </geometry>
      <material name="r_hand_0">
        <color rgba="0.87 0.72 0.6 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0945" rpy="0 -0 0"/>
      <geometry>
        <box size="0.0875 0.03 0.189"/>
      </geometry>
    </collision>
  </link>
  <link name="fingertip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="grasp_site">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="r_shoulder_flex" type="revolute">
    <origin xyz="0 -0.226625 1.4315" rpy="0 -0 0"/>
    <parent link="human_base"/>
    <child link="r_shoulder_flex_link"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.047198" upper="3.141593" effort="100" velocity="6"/>
  </joint>
  <joint name="r_shoulder_abd" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="r_shoulder_flex_link"/>
    <child link="r_shoulder_abd_link"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.523599" upper="3.141593" effort="100" velocity="6"/>
  </joint>
  <joint name="r_shoulder_rot" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="r_shoulder_abd_link"/>
    <child link="r_upper_arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.570796" upper="1.22173" effort="100" velocity="6"/>
  </joint>
  <joint name="r_elbow_flex" type="revolute">
    <origin xyz="0 0 -0.3255" rpy="0 -0 0"/>
    <parent link="r_upper_arm"/>
    <child link="r_elbow_link"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.617994" effort="100" velocity="6"/>
  </joint>
  <joint name="r_forearm_pro" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="r_elbow_link"/>
    <child link="r_forearm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.396263" upper="1.396263" effort="100" velocity="6"/>
  </joint>
  <joint name="r_wrist_flex" type="revolute">
    <origin xyz="0 0 -0.2555" rpy="0 -0 0"/>
    <parent link="r_forearm"/>
    <child link="r_wrist_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.22173" upper="1.396263" effort="100" velocity="6"/>
  </joint>
  <joint name="r_wrist_dev" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="r_wrist_link"/>
    <child link="r_hand"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.523599" upper="0.349066" effort="100" velocity="6"/>
  </joint>
  <joint name="r_fingertip" type="fixed">
    <origin xyz="0 0 -0.189" rpy="0 -0 0"/>
    <parent link="r_hand"/>
    <child link="fingertip"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
  <joint name="r_grasp_site" type="fixed">
    <origin xyz="0 0 -0.095634" rpy="0 -0 0"/>
    <parent link="r_hand"/>
    <child link="grasp_site"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
</robot>