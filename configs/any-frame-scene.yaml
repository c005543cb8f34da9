# An any-frame model for camera clouds of grasps: one view with range noise, the grasped object
# (sphere, cylinder or box) and a table in three clouds of four (the fourth complete and clean),
# and a hand-mask head (--model.segment) telling the hand's points from the object's and the
# table's; its probabilities weight the pooling, the coarse pose and the refinement
# (docs/inference.md, section 5). Fine-tuned from the shipped any-frame model: objects and tables
# from the start slowed the pose's learning (76 degrees after 4,000 steps).
# Measured (docs/inference.md, section 5): not good enough to ship. The mask learns (88% of a
# scene's points right) but the pose on scenes stays at 63 degrees, and bare views, which this
# mix never shows, get worse (the mask calls 41% of their points foreign).
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml --config configs/any-frame-scene.yaml
model:
  segment: true
  init_from: grippers/allegro/pretrained/dense-any-frame.ckpt
  lr: 1.0e-3                   # half the first run's: the weights start trained
trainer:
  max_steps: 10000
  max_time: "00:03:00:00"      # a cap: the measured run stopped at the default's 1 hour, step 9,100
data:
  sensor:
    object: any
    table: true
    share: 0.75
