# An any-frame model (the shipped grippers/allegro/pretrained/any-frame.ckpt): clouds in the frame
# of a camera placed around the hand (its direction uniform over the sphere, 0.3-0.7 m away,
# rolled at random: the root frame's rotation uniform over SO(3)); on half of the clouds what a
# depth camera sees (one view, range noise of 1 mm at 0.5 m, a grasped object and a table), the
# other half complete and clean. The model estimates the root frame's pose with the joints
# (docs/inference.md, section 5).
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml
model:
  pose: true
data:
  sensor:
    camera: true
    view: true
    range_noise_mm: 1.0
    object: any
    table: true
    share: 0.5
