<?xml version="1.0"?>
<!-- Robotiq 3-Finger Adaptive Robot Gripper, written for gripper-cvae (no package carries its
     model). Kinematics as in the public ROS description (robotiq_3f_gripper_visualization):
     three fingers of three revolute joints each with its limits (joint_1 [0.0495, 1.2218],
     joint_2 [0, 1.5708], joint_3 [-1.2217, -0.0523] rad) and the two scissor joints that turn
     fingers 1 and 2 about the palm normal (11 joints, as MultiDex uses them). Geometry is
     primitive boxes at approximately the real link sizes (proximal 57 mm, medial 38 mm, distal
     33 mm + rounded tip; palm 100 x 90 x 60 mm); fingers 1 and 2 face the middle finger across
     the palm, and every finger closes towards the palm's centre line. -->
<robot name="robotiq_3f">
  <link name="palm"><visual><origin xyz="0 0 0.03"/><geometry><box size="0.1 0.09 0.06"/></geometry></visual></link>
  <link name="finger_1_link_0"><visual><origin xyz="0 0 0.01"/><geometry><box size="0.03 0.03 0.02"/></geometry></visual></link>
  <link name="finger_1_link_1"><visual><origin xyz="0 0 0.0285"/><geometry><box size="0.024 0.022 0.057"/></geometry></visual></link>
  <link name="finger_1_link_2"><visual><origin xyz="0 0 0.019"/><geometry><box size="0.024 0.02 0.038"/></geometry></visual></link>
  <link name="finger_1_link_3"><visual><origin xyz="0 0 0.0165"/><geometry><box size="0.024 0.018 0.033"/></geometry></visual>
    <visual><origin xyz="0 0 0.033" rpy="0 1.5708 0"/><geometry><cylinder radius="0.009" length="0.024"/></geometry></visual></link>
  <joint name="palm_finger_1_joint" type="revolute">
    <parent link="palm"/><child link="finger_1_link_0"/><origin xyz="0.036 -0.03 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1784" upper="0.192" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_1_joint_1" type="revolute">
    <parent link="finger_1_link_0"/><child link="finger_1_link_1"/><origin xyz="0 0 0.02"/><axis xyz="-1 0 0"/>
    <limit lower="0.0495" upper="1.2218" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_1_joint_2" type="revolute">
    <parent link="finger_1_link_1"/><child link="finger_1_link_2"/><origin xyz="0 0 0.057"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.5708" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_1_joint_3" type="revolute">
    <parent link="finger_1_link_2"/><child link="finger_1_link_3"/><origin xyz="0 0 0.038"/><axis xyz="-1 0 0"/>
    <limit lower="-1.2217" upper="-0.0523" effort="60" velocity="1"/>
  </joint>
  <link name="finger_2_link_0"><visual><origin xyz="0 0 0.01"/><geometry><box size="0.03 0.03 0.02"/></geometry></visual></link>
  <link name="finger_2_link_1"><visual><origin xyz="0 0 0.0285"/><geometry><box size="0.024 0.022 0.057"/></geometry></visual></link>
  <link name="finger_2_link_2"><visual><origin xyz="0 0 0.019"/><geometry><box size="0.024 0.02 0.038"/></geometry></visual></link>
  <link name="finger_2_link_3"><visual><origin xyz="0 0 0.0165"/><geometry><box size="0.024 0.018 0.033"/></geometry></visual>
    <visual><origin xyz="0 0 0.033" rpy="0 1.5708 0"/><geometry><cylinder radius="0.009" length="0.024"/></geometry></visual></link>
  <joint name="palm_finger_2_joint" type="revolute">
    <parent link="palm"/><child link="finger_2_link_0"/><origin xyz="-0.036 -0.03 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.192" upper="0.1784" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_2_joint_1" type="revolute">
    <parent link="finger_2_link_0"/><child link="finger_2_link_1"/><origin xyz="0 0 0.02"/><axis xyz="-1 0 0"/>
    <limit lower="0.0495" upper="1.2218" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_2_joint_2" type="revolute">
    <parent link="finger_2_link_1"/><child link="finger_2_link_2"/><origin xyz="0 0 0.057"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.5708" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_2_joint_3" type="revolute">
    <parent link="finger_2_link_2"/><child link="finger_2_link_3"/><origin xyz="0 0 0.038"/><axis xyz="-1 0 0"/>
    <limit lower="-1.2217" upper="-0.0523" effort="60" velocity="1"/>
  </joint>
  <link name="finger_middle_link_0"><visual><origin xyz="0 0 0.01"/><geometry><box size="0.03 0.03 0.02"/></geometry></visual></link>
  <link name="finger_middle_link_1"><visual><origin xyz="0 0 0.0285"/><geometry><box size="0.024 0.022 0.057"/></geometry></visual></link>
  <link name="finger_middle_link_2"><visual><origin xyz="0 0 0.019"/><geometry><box size="0.024 0.02 0.038"/></geometry></visual></link>
  <link name="finger_middle_link_3"><visual><origin xyz="0 0 0.0165"/><geometry><box size="0.024 0.018 0.033"/></geometry></visual>
    <visual><origin xyz="0 0 0.033" rpy="0 1.5708 0"/><geometry><cylinder radius="0.009" length="0.024"/></geometry></visual></link>
  <joint name="palm_finger_middle_joint" type="fixed">
    <parent link="palm"/><child link="finger_middle_link_0"/><origin xyz="0 0.03 0.06" rpy="0 0 3.14159265"/>
  </joint>
  <joint name="finger_middle_joint_1" type="revolute">
    <parent link="finger_middle_link_0"/><child link="finger_middle_link_1"/><origin xyz="0 0 0.02"/><axis xyz="-1 0 0"/>
    <limit lower="0.0495" upper="1.2218" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_middle_joint_2" type="revolute">
    <parent link="finger_middle_link_1"/><child link="finger_middle_link_2"/><origin xyz="0 0 0.057"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.5708" effort="60" velocity="1"/>
  </joint>
  <joint name="finger_middle_joint_3" type="revolute">
    <parent link="finger_middle_link_2"/><child link="finger_middle_link_3"/><origin xyz="0 0 0.038"/><axis xyz="-1 0 0"/>
    <limit lower="-1.2217" upper="-0.0523" effort="60" velocity="1"/>
  </joint>
</robot>
