# SAKE EZGripper (dual): two opposed two-link fingers, 4 joints. No package carries its
# model; ezgripper.urdf is ours, written from the public kinematics with primitive geometry.
description: SAKE Robotics EZGripper dual (primitive geometry), 4 DoF
model:
  urdf: ezgripper.urdf
palm:
  link: palm
  normal: [0, 0, 1]     # the fingers close over the palm's top face, from both sides
fingers:
  left: left_L1
  right: right_L1
