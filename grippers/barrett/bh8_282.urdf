<?xml version="1.0"?>
<!-- Barrett BH8-282, written for gripper-cvae from the published kinematics of the BSD-licensed
     bhand_model description (joint origins, axes and limits in metres/radians). Geometry is
     primitive boxes and cylinders at the real link dimensions (palm 90 mm across, proximal
     50 mm, medial 70 mm, distal 48 mm + rounded tip). Coupling of the real hand as mimic joints:
     the two spread joints share one motor (finger 2 = -finger 1) and each distal joint follows
     its medial joint at 0.32 (about 1:3), leaving 4 actuated DoF. q = 0 is the flat, open hand;
     closing the fingers is negative. -->
<robot name="barrett_bh8_282">
  <link name="bh_base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.083"/></geometry>
    </visual>
  </link>
  <link name="finger_1_prox_link">
    <visual>
      <origin xyz="-0.025 0 0.017" rpy="0 0 0"/>
      <geometry><box size="0.05 0.028 0.034"/></geometry>
    </visual>
  </link>
  <link name="finger_1_med_link">
    <visual>
      <origin xyz="-0.035 0.0015 0" rpy="0 0 0"/>
      <geometry><box size="0.07 0.02 0.025"/></geometry>
    </visual>
  </link>
  <link name="finger_1_dist_link">
    <visual>
      <origin xyz="-0.024 0.001 0" rpy="0 0 0"/>
      <geometry><box size="0.048 0.018 0.022"/></geometry>
    </visual>
    <visual>
      <origin xyz="-0.048 0.001 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.009" length="0.022"/></geometry>
    </visual>
  </link>
  <link name="finger_2_prox_link">
    <visual>
      <origin xyz="-0.025 0 0.017" rpy="0 0 0"/>
      <geometry><box size="0.05 0.028 0.034"/></geometry>
    </visual>
  </link>
  <link name="finger_2_med_link">
    <visual>
      <origin xyz="-0.035 0.0017 0" rpy="0 0 0"/>
      <geometry><box size="0.07 0.02 0.025"/></geometry>
    </visual>
  </link>
  <link name="finger_2_dist_link">
    <visual>
      <origin xyz="-0.024 0.001 0" rpy="0 0 0"/>
      <geometry><box size="0.048 0.018 0.022"/></geometry>
    </visual>
    <visual>
      <origin xyz="-0.048 0.001 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.009" length="0.022"/></geometry>
    </visual>
  </link>
  <link name="finger_3_med_link">
    <visual>
      <origin xyz="-0.035 0.0015 0" rpy="0 0 0"/>
      <geometry><box size="0.07 0.02 0.025"/></geometry>
    </visual>
  </link>
  <link name="finger_3_dist_link">
    <visual>
      <origin xyz="-0.024 0.001 0" rpy="0 0 0"/>
      <geometry><box size="0.048 0.018 0.022"/></geometry>
    </visual>
    <visual>
      <origin xyz="-0.048 0.001 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.009" length="0.022"/></geometry>
    </visual>
  </link>
  <joint name="finger_1_prox_joint" type="revolute">
    <parent link="bh_base_link"/>
    <child link="finger_1_prox_link"/>
    <origin xyz="0.025 0 0.0415" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141" upper="0" effort="5" velocity="2"/>
  </joint>
  <joint name="finger_1_med_joint" type="revolute">
    <parent link="finger_1_prox_link"/>
    <child link="finger_1_med_link"/>
    <origin xyz="-0.05 0 0.0339" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.44" upper="0" effort="5" velocity="2"/>
  </joint>
  <joint name="finger_1_dist_joint" type="revolute">
    <parent link="finger_1_med_link"/>
    <child link="finger_1_dist_link"/>
    <origin xyz="-0.069936 0.003 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785" upper="0" effort="5" velocity="2"/>
    <mimic joint="finger_1_med_joint" multiplier="0.32" offset="0"/>
  </joint>
  <joint name="finger_2_prox_joint" type="revolute">
    <parent link="bh_base_link"/>
    <child link="finger_2_prox_link"/>
    <origin xyz="-0.025 0 0.0415" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="3.141" effort="5" velocity="2"/>
    <mimic joint="finger_1_prox_joint" multiplier="-1.0" offset="0"/>
  </joint>
  <joint name="finger_2_med_joint" type="revolute">
    <parent link="finger_2_prox_link"/>
    <child link="finger_2_med_link"/>
    <origin xyz="-0.05 0 0.0339" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.44" upper="0" effort="5" velocity="2"/>
  </joint>
  <joint name="finger_2_dist_joint" type="revolute">
    <parent link="finger_2_med_link"/>
    <child link="finger_2_dist_link"/>
    <origin xyz="-0.069917 0.0034 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785" upper="0" effort="5" velocity="2"/>
    <mimic joint="finger_2_med_joint" multiplier="0.32" offset="0"/>
  </joint>
  <joint name="finger_3_med_joint" type="revolute">
    <parent link="bh_base_link"/>
    <child link="finger_3_med_link"/>
    <origin xyz="0 -0.05 0.0754" rpy="1.5708 0 1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.44" upper="0" effort="5" velocity="2"/>
  </joint>
  <joint name="finger_3_dist_joint" type="revolute">
    <parent link="finger_3_med_link"/>
    <child link="finger_3_dist_link"/>
    <origin xyz="-0.069936 0.003 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785" upper="0" effort="5" velocity="2"/>
    <mimic joint="finger_3_med_joint" multiplier="0.32" offset="0"/>
  </joint>
</robot>
