# An any-frame model (the shipped grippers/allegro/pretrained/dense-any-frame.ckpt): clouds in the
# frame of a camera placed around the hand (its direction uniform over the sphere, 0.3-0.7 m
# away, rolled at random: the root frame's rotation uniform over SO(3)); half of the clouds are
# the one view that camera sees, with range noise of 1 mm at 0.5 m, the other half complete and
# clean. The model estimates the root frame's pose with the joints (docs/inference.md, section 5).
# Grasped objects and tables (--data.sensor.object any --data.sensor.table true) slowed the pose's
# learning (docs/inference.md, section 5: 76 degrees after 4,000 steps against 7.7 after 3,000
# without them), so this config leaves them out.
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml
model:
  pose: true
  lr_schedule: cosine          # over max_steps
trainer:
  max_steps: 30000
data:
  batches_per_epoch: 1000
  sensor:
    camera: true
    view: true
    range_noise_mm: 1.0
    share: 0.5
