# PSYONIC Ability Hand (right): 5 fingers, 6 actuated joints; each finger's distal joint
# follows its proximal one (URDF <mimic>). URDF and meshes: the model carried by the
# mani-skill 3.0.1 wheel, fetched and cached on first use, never copied into this repository.
description: PSYONIC Ability Hand, right, 6 actuated joints + 4 mimic
model:
  urdf: ability_hand_right.urdf
  source:
    wheel: mani-skill==3.0.1
    sha256: 685de2f03c300b1ede49881a1bf6306ad062082d39c8d3be8b8e85603f32e33a
    subfolder: mani_skill/assets/robots/ability_hand
fingers:
  index: index_L1
  middle: middle_L1
  ring: ring_L1
  pinky: pinky_L1
  thumb: thumb_L1
finger_groups:
  generic: [index, middle, ring, pinky]
  thumb: [thumb]
