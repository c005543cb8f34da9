# Barrett BH8-282: three fingers, spread of fingers 1 and 2 coupled, distal joints coupled
# to medial joints, 4 actuated DoF. No package carries its model; bh8_282.urdf is ours,
# written from the published kinematic facts with primitive geometry.
description: Barrett BH8-282 (primitive geometry, mimic coupling), 4 DoF
model:
  urdf: bh8_282.urdf
palm:
  link: bh_base_link
  normal: [0, 0, 1]     # the fingers close from the flat hand up over the palm's top face
collision:
  delta: 0.025
fingers:
  finger_1: finger_1_prox_link
  finger_2: finger_2_prox_link
  finger_3: finger_3_med_link
finger_groups:
  generic: [finger_1, finger_2]
  thumb: [finger_3]
