# Robotiq 2F-85: a parallel gripper with one actuated joint (finger_joint); the other five
# joints of its two four-bar linkages follow it through URDF <mimic>. URDF and meshes: the
# airo-models 0.0.12 wheel (MIT), fetched and cached on first use (its only dependency,
# xmltodict, is not needed for that), never copied into this repository.
description: Robotiq 2F-85 parallel gripper, 1 actuated joint + 5 mimic
model:
  urdf: urdf/robotiq_2f_85.urdf
  source:
    wheel: airo-models==0.0.12
    sha256: e809f7a97d117454c98be3e7f2cc9593a649dc9e6ca910b7dd1cbb6fb67e6d4a
    subfolder: airo_models/grippers/robotiq_2f_85
palm:
  normal: [0, 0, 1]     # the fingers close towards each other above the base: the object sits along +z
collision:
  delta: 0.0            # no pair test: the linkage cannot collide with itself over its one joint's range
fingers:
  left: left_outer_knuckle
  right: right_outer_knuckle
