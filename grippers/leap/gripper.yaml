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
fingers:                # LEAP's joint numbering: index id0-3, middle id4-7, ring id8-11, thumb id12-15
  index: hnx330_n102_10
  middle: hnx330_n102_3
  ring: hnx330_n102_12
  thumb: hnx330_n102_8
finger_groups:
  generic: [index, middle, ring]
  thumb: [thumb]
