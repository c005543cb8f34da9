# Robotiq 3-Finger Adaptive Gripper: two scissor-mounted fingers facing a middle finger,
# 11 joints. No package carries its model; robotiq_3f.urdf is ours, written from the public
# kinematics with primitive geometry (see its header).
description: Robotiq 3-Finger Adaptive Gripper (primitive geometry), 11 DoF
model:
  urdf: robotiq_3f.urdf
palm:
  link: palm
  normal: [0, 0, 1]     # the fingers close over the palm's top face, from both sides
fingers:
  finger_1: finger_1_link_0
  finger_2: finger_2_link_0
  finger_middle: finger_middle_link_0
finger_groups:
  generic: [finger_1, finger_2]
  thumb: [finger_middle]
