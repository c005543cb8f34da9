<?xml version="1.0"?>
<!-- SAKE Robotics EZGripper (dual), written for gripper-cvae (no package carries its model):
     two opposed underactuated fingers, each a proximal link (52 mm) and a distal link (40 mm +
     rounded tip) on revolute joints of range [0, 1.94] rad, as in its public ROS description
     (4 joints, as MultiDex uses them). Geometry is primitive boxes at approximately the real
     sizes (palm 80 x 70 x 45 mm); at q = 0 the fingers point straight up, and positive angles
     close them towards each other over the palm. -->
<robot name="ezgripper">
  <link name="palm"><visual><origin xyz="0 0 0.0225"/><geometry><box size="0.08 0.07 0.045"/></geometry></visual></link>
  <link name="left_L1"><visual><origin xyz="0 0 0.026"/><geometry><box size="0.018 0.03 0.052"/></geometry></visual></link>
  <link name="left_L2"><visual><origin xyz="0 0 0.02"/><geometry><box size="0.016 0.028 0.04"/></geometry></visual>
    <visual><origin xyz="0 0 0.04" rpy="1.5708 0 0"/><geometry><cylinder radius="0.008" length="0.028"/></geometry></visual></link>
  <joint name="left_knuckle_palm_L1" type="revolute">
    <parent link="palm"/><child link="left_L1"/><origin xyz="0.03 0 0.045" rpy="0 0 3.14159265"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.94" effort="10" velocity="1"/>
  </joint>
  <joint name="left_knuckle_L1_L2" type="revolute">
    <parent link="left_L1"/><child link="left_L2"/><origin xyz="0 0 0.052"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.94" effort="10" velocity="1"/>
  </joint>
  <link name="right_L1"><visual><origin xyz="0 0 0.026"/><geometry><box size="0.018 0.03 0.052"/></geometry></visual></link>
  <link name="right_L2"><visual><origin xyz="0 0 0.02"/><geometry><box size="0.016 0.028 0.04"/></geometry></visual>
    <visual><origin xyz="0 0 0.04" rpy="1.5708 0 0"/><geometry><cylinder radius="0.008" length="0.028"/></geometry></visual></link>
  <joint name="right_knuckle_palm_L1" type="revolute">
    <parent link="palm"/><child link="right_L1"/><origin xyz="-0.03 0 0.045" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.94" effort="10" velocity="1"/>
  </joint>
  <joint name="right_knuckle_L1_L2" type="revolute">
    <parent link="right_L1"/><child link="right_L2"/><origin xyz="0 0 0.052"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.94" effort="10" velocity="1"/>
  </joint>
</robot>
