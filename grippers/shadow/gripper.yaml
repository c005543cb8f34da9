# Shadow Dexterous Hand: 5 fingers, 24 revolute joints in the URDF. The two wrist joints are
# held at 0 and the forearm and wrist left out of clouds, so the model reads the 22 finger
# joints (as in MultiDex). URDF and meshes: genesis-world 1.4.5 wheel (Apache-2.0 package),
# fetched and cached on first use, never copied into this repository.
description: Shadow Dexterous Hand (22 finger joints; wrist held at 0)
model:
  urdf: shadow_hand.urdf
  source:
    wheel: genesis-world==1.4.5
    sha256: 7ce8fcc8b0af9a87907e550b5f373b27af3f6ca622e843ce12dc51e8a93a03fd
    subfolder: genesis/assets/urdf/shadow_hand
joints:
  fixed: {forearm_joint: 0.0, wrist_joint: 0.0}
palm:
  link: palm
  normal: [0, -1, 0]   # the fingers flex about +x towards -y
links:
  exclude: [forearm, wrist]
collision:
  delta: 0.02
fingers:
  thumb: thumb_base
  index: index_finger_knuckle
  middle: middle_finger_knuckle
  ring: ring_finger_knuckle
  little: little_finger_metacarpal
finger_groups:
  generic: [index, middle, ring, little]
  thumb: [thumb]
# Other layouts' names for these joints (gripper_cvae.grasps.joint_map): ours = sign * theirs + offset.
# Axes, limits and frames compared joint by joint with each project's model file.
aliases:
  dexgraspnet:
    description: >-
      DexGraspNet's and UniDexGrasp's MJCF Shadow (PKU-EPIC/DexGraspNet
      grasp_generation/mjcf/shadow_hand_wrist_free.xml): joints numbered from the tip, the first and
      middle fingers' abduction and the thumb's last two axes flipped; its root body is the palm
    base: palm
    joints:
      robot0:FFJ3: {joint: index_finger_joint1, sign: -1, range: [-0.349, 0.349]}
      robot0:FFJ2: {joint: index_finger_joint2, range: [0, 1.571]}
      robot0:FFJ1: {joint: index_finger_joint3, range: [0, 1.571]}
      robot0:FFJ0: {joint: index_finger_joint4, range: [0, 1.571]}
      robot0:MFJ3: {joint: middle_finger_joint1, sign: -1, range: [-0.349, 0.349]}
      robot0:MFJ2: {joint: middle_finger_joint2, range: [0, 1.571]}
      robot0:MFJ1: {joint: middle_finger_joint3, range: [0, 1.571]}
      robot0:MFJ0: {joint: middle_finger_joint4, range: [0, 1.571]}
      robot0:RFJ3: {joint: ring_finger_joint1, range: [-0.349, 0.349]}
      robot0:RFJ2: {joint: ring_finger_joint2, range: [0, 1.571]}
      robot0:RFJ1: {joint: ring_finger_joint3, range: [0, 1.571]}
      robot0:RFJ0: {joint: ring_finger_joint4, range: [0, 1.571]}
      robot0:LFJ4: {joint: little_finger_joint1, range: [0, 0.785]}
      robot0:LFJ3: {joint: little_finger_joint2, range: [-0.349, 0.349]}
      robot0:LFJ2: {joint: little_finger_joint3, range: [0, 1.571]}
      robot0:LFJ1: {joint: little_finger_joint4, range: [0, 1.571]}
      robot0:LFJ0: {joint: little_finger_joint5, range: [0, 1.571]}
      robot0:THJ4: {joint: thumb_joint1, range: [-1.047, 1.047]}
      robot0:THJ3: {joint: thumb_joint2, range: [0, 1.222]}
      robot0:THJ2: {joint: thumb_joint3, range: [-0.209, 0.209]}
      robot0:THJ1: {joint: thumb_joint4, sign: -1, range: [-0.524, 0.524]}
      robot0:THJ0: {joint: thumb_joint5, sign: -1, range: [-1.571, 0]}
  bodex:
    description: >-
      BODex's Shadow (JYChen18/BODex src/curobo/content/assets/robot/shadow_hand/right_sim.urdf, the
      Shadow's own rh_ names, J1 at the tip): the same axes as this URDF; its pose is of rh_palm
    base: palm
    joints:
      rh_FFJ4: {joint: index_finger_joint1, range: [-0.349066, 0.349066]}
      rh_FFJ3: {joint: index_finger_joint2, range: [-0.261799, 1.5708]}
      rh_FFJ2: {joint: index_finger_joint3, range: [0, 1.5708]}
      rh_FFJ1: {joint: index_finger_joint4, range: [0, 1.5708]}
      rh_MFJ4: {joint: middle_finger_joint1, range: [-0.349066, 0.349066]}
      rh_MFJ3: {joint: middle_finger_joint2, range: [-0.261799, 1.5708]}
      rh_MFJ2: {joint: middle_finger_joint3, range: [0, 1.5708]}
      rh_MFJ1: {joint: middle_finger_joint4, range: [0, 1.5708]}
      rh_RFJ4: {joint: ring_finger_joint1, range: [-0.349066, 0.349066]}
      rh_RFJ3: {joint: ring_finger_joint2, range: [-0.261799, 1.5708]}
      rh_RFJ2: {joint: ring_finger_joint3, range: [0, 1.5708]}
      rh_RFJ1: {joint: ring_finger_joint4, range: [0, 1.5708]}
      rh_LFJ5: {joint: little_finger_joint1, range: [0, 0.785398]}
      rh_LFJ4: {joint: little_finger_joint2, range: [-0.349066, 0.349066]}
      rh_LFJ3: {joint: little_finger_joint3, range: [-0.261799, 1.5708]}
      rh_LFJ2: {joint: little_finger_joint4, range: [0, 1.5708]}
      rh_LFJ1: {joint: little_finger_joint5, range: [0, 1.5708]}
      rh_THJ5: {joint: thumb_joint1, range: [-1.0472, 1.0472]}
      rh_THJ4: {joint: thumb_joint2, range: [0, 1.22173]}
      rh_THJ3: {joint: thumb_joint3, range: [-0.20944, 0.20944]}
      rh_THJ2: {joint: thumb_joint4, range: [-0.698132, 0.698132]}
      rh_THJ1: {joint: thumb_joint5, range: [-0.261799, 1.5708]}
