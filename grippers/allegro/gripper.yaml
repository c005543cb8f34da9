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
