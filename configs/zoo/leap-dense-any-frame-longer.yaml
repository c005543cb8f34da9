# The LEAP's any-frame model, trained on a third time (issue 28: any-frame LEAP): the second run
# (leap-dense-any-frame-long) took the judge's figures from 39.4 / 21.9 to 34.3 / 15.8 degrees
# (its sensor's views / complete clouds), with its best validation at step 50,000 of 60,000, so
# it was still learning. This run starts from those weights (the LEAP any-frame model shipped at
# commit 2bbe2bf) for 60,000 steps more at a quarter of the first run's learning rate, a fresh
# cosine, on the same clouds. Shipped as grippers/leap/pretrained/dense-any-frame.ckpt if better on both.
configs: [configs/default.yaml, configs/any-frame.yaml]
gripper: leap
cloud: dense
frame: any
seed: 2
max_steps: 60000
priority: 5
options:
  model.init_from: grippers/leap/pretrained/dense-any-frame.ckpt
  model.lr: 5.0e-4
