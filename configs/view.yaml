# A camera's view (issue 27): the any-frame model fine-tuned on clouds like a depth camera's. The
# project's pinhole camera 0.3-0.7 m from the hand (perspective, its direction uniform over the
# sphere), range noise of 1 mm at 0.5 m growing with the square of the depth along each ray; in
# three clouds of four, one view, and in half of those a grasped object (sphere, cylinder or box)
# and a table beneath (what scene preparation leaves of it near the hand); the fourth complete and
# clean, so that complete clouds keep their figures. A hand-mask head (--model.segment) tells the
# hand's points from the others. Trained across sessions by the zoo (configs/zoo/allegro-dense-view-any-frame.yaml).
# gripper-cvae fit --config configs/default.yaml --config configs/any-frame.yaml --config configs/view.yaml
model:
  segment: true
  # the shipped any-frame model; the zoo's first view run started from the one shipped before
  # this run's successor replaced it (commit 2ed0873's file; docs/pretrained.md, stage 1)
  init_from: grippers/allegro/pretrained/dense-any-frame.ckpt
  lr: 1.0e-3                   # half the first run's: the weights start trained
data:
  sensor:
    pinhole: true
    object: any
    table: true
    foreign_share: 0.5
    share: 0.75
