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
