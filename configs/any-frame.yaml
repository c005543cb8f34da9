# An any-frame model: clouds in the frame of a camera placed around the hand (its direction
# uniform over the sphere, 0.3-0.7 m away, rolled at random: the root frame's rotation uniform
# over SO(3)); the model estimates the root frame's pose with the joints (docs/inference.md).
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml
model:
  pose: true
data:
  sensor:
    camera: true
