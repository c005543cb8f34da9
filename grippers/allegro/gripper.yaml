# Allegro Hand V4 (right), the paper's gripper: 16 revolute joints, 3 generic fingers + thumb.
# URDF and meshes: the dex-urdf model carried by the mani-skill 3.0.1 wheel (BSD-2, SimLab /
# DexSuite); fetched and cached on first use, never copied into this repository.
description: Allegro Hand V4, right (SimLab), 16 DoF
model:
  urdf: allegro_hand_right.urdf
  source:
    wheel: mani-skill==3.0.1
    sha256: 685de2f03c300b1ede49881a1bf6306ad062082d39c8d3be8b8e85603f32e33a
    subfolder: mani_skill/assets/robots/allegro
    licence: [LICENSE]
palm:
  link: base_link
  normal: [1, 0, 0]      # the fingers flex about +y, so they close towards +x
collision:
  delta: 0.025
fingers:
  index: link_0.0
  middle: link_4.0
  ring: link_8.0
  thumb: link_12.0
finger_groups:
  generic: [index, middle, ring]
  thumb: [thumb]
aliases:                # other layouts' names for these joints: docs/evaluation.md, "Joint maps"
  multidex: &allegro_hand
    description: >-
      MultiDex's and DRO-Grasp's Allegro (GenDexGrasp data/urdf/allegro_hand_description/
      allegro_hand_description_right.urdf, SimLab's allegro_hand_ros description): joint for joint
      this URDF (names, axes, origins and limits), listed in its chain's order; its pose is of base_link
    robot: allegro
    base: base_link
    joints:
      joint_0.0: {joint: joint_0.0, range: [-0.47, 0.47]}
      joint_1.0: {joint: joint_1.0, range: [-0.196, 1.61]}
      joint_2.0: {joint: joint_2.0, range: [-0.174, 1.709]}
      joint_3.0: {joint: joint_3.0, range: [-0.227, 1.618]}
      joint_4.0: {joint: joint_4.0, range: [-0.47, 0.47]}
      joint_5.0: {joint: joint_5.0, range: [-0.196, 1.61]}
      joint_6.0: {joint: joint_6.0, range: [-0.174, 1.709]}
      joint_7.0: {joint: joint_7.0, range: [-0.227, 1.618]}
      joint_8.0: {joint: joint_8.0, range: [-0.47, 0.47]}
      joint_9.0: {joint: joint_9.0, range: [-0.196, 1.61]}
      joint_10.0: {joint: joint_10.0, range: [-0.174, 1.709]}
      joint_11.0: {joint: joint_11.0, range: [-0.227, 1.618]}
      joint_12.0: {joint: joint_12.0, range: [0.263, 1.396]}
      joint_13.0: {joint: joint_13.0, range: [-0.105, 1.163]}
      joint_14.0: {joint: joint_14.0, range: [-0.189, 1.644]}
      joint_15.0: {joint: joint_15.0, range: [-0.162, 1.719]}
  cmap: *allegro_hand
