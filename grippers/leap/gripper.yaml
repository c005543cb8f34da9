# A LEAP-type hand (ghand's LEAP V1 KAIZEN, right): 16 revolute joints, four fingers. URDF
# and meshes (an Onshape export: 108 links, 103 visuals over 25 part files) from the ghand
# 0.1.0 wheel (Apache-2.0, its licence unpacked beside it), fetched and cached on first use,
# never copied into this repository.
description: LEAP-type hand (ghand LEAP V1 KAIZEN), right, 16 DoF
model:
  urdf: urdf/ghand_right.urdf
  source:
    wheel: ghand==0.1.0
    sha256: 2f36c7694b99adad6036f650cb69e54b062bc243f0ca920b96fcfc989fa92b0f
    subfolder: ghand/assets/models
links:
  merge_fixed: true     # every screw, cover and servo is its own link on a fixed joint
fingers:                # by place, as the LEAP's own URDF has them: index id8-11 (beside the thumb), middle
  index: hnx330_n102_12 # id4-7, ring id0-3 (ghand numbers the fingers from the other side), thumb id12-15
  middle: hnx330_n102_3
  ring: hnx330_n102_10
  thumb: hnx330_n102_8
finger_groups:
  generic: [index, middle, ring]
  thumb: [thumb]
aliases:                # other layouts' names for these joints: docs/evaluation.md, "Joint maps"
  cmap: &leap_hand
    description: >-
      The LEAP's own URDF (leap-hand/LEAP_Hand_Sim assets/leap_hand/robot.urdf), as DRO-Grasp's leaphand:
      joints "0".."15", every axis the opposite of ghand's, its index (0-3) ghand's id8-11 and its ring
      (8-11) ghand's id0-3; its pose is of palm_lower, 57.6 mm, 33.4 mm, -11.4 mm from this URDF's root
    robot: leaphand
    base: root
    origin: {xyz: [0.0576, 0.0334, -0.0114]}
    joints:
      "1": {joint: id9, sign: -1, range: [-0.314, 2.23]}
      "0": {joint: id8, sign: -1, range: [-1.047, 1.047]}
      "2": {joint: id10, sign: -1, range: [-0.506, 1.885]}
      "3": {joint: id11, sign: -1, range: [-0.366, 2.042]}
      "5": {joint: id5, sign: -1, range: [-0.314, 2.23]}
      "4": {joint: id4, sign: -1, range: [-1.047, 1.047]}
      "6": {joint: id6, sign: -1, range: [-0.506, 1.885]}
      "7": {joint: id7, sign: -1, range: [-0.366, 2.042]}
      "9": {joint: id1, sign: -1, range: [-0.314, 2.23]}
      "8": {joint: id0, sign: -1, range: [-1.047, 1.047]}
      "10": {joint: id2, sign: -1, range: [-0.506, 1.885]}
      "11": {joint: id3, sign: -1, range: [-0.366, 2.042]}
      "12": {joint: id12, sign: -1, range: [-0.349, 2.094]}
      "13": {joint: id13, sign: -1, range: [-0.47, 2.443]}
      "14": {joint: id14, sign: -1, range: [-1.2, 1.9]}
      "15": {joint: id15, sign: -1, range: [-1.34, 1.88]}
  multidex: *leap_hand
