# Inspire RH56DFX (right): 5 fingers, 6 actuated joints (thumb yaw and pitch, one per
# finger); the other joints follow through URDF <mimic>. The wrist's two joints are held at
# 0 and its links left out of the clouds. URDF and glb meshes: the model carried by the
# mani-skill 3.0.1 wheel, fetched and cached on first use, never copied into this repository.
description: Inspire RH56DFX, right, 6 actuated joints + 6 mimic
model:
  urdf: urdf/inspire_hand_right.urdf
  source:
    wheel: mani-skill==3.0.1
    sha256: 685de2f03c300b1ede49881a1bf6306ad062082d39c8d3be8b8e85603f32e33a
    subfolder: mani_skill/assets/robots/inspire_hand/RH56DFX-2LR
joints:
  fixed: {right_hand_wrist_pitch_joint: 0.0, right_hand_wrist_yaw_joint: 0.0}
palm:
  link: right_hand_hand_base_link
links:
  exclude: [right_hand_wrist_base_link, right_hand_wrist_link]
fingers:
  index: right_hand_index_proximal
  middle: right_hand_middle_proximal
  ring: right_hand_ring_proximal
  pinky: right_hand_pinky_proximal
  thumb: right_hand_thumb_metacarpal_base
finger_groups:
  generic: [index, middle, ring, pinky]
  thumb: [thumb]
