# The LEAP's any-frame model, trained on a fourth time (issue 28: any-frame LEAP): the third run
# (leap-dense-any-frame-longer) took the judge's figures from 34.3 / 15.8 / 60.4 to 31.7 / 11.7 /
# 59.7 degrees (its sensor's views / complete clouds / ray-cast views), with its best validation
# at step 57,000 of 60,000, so it was still learning. This run starts from those weights (the LEAP
# any-frame model shipped at commit e363d0a) for 60,000 steps more at half the third run's learning
# rate, a fresh cosine, on the same clouds. Shipped as grippers/leap/pretrained/dense-any-frame.ckpt
# if better on all three.
configs: [configs/default.yaml, configs/any-frame.yaml]
gripper: leap
cloud: dense
frame: any
seed: 3
max_steps: 60000
priority: 7
options:
  model.init_from: grippers/leap/pretrained/dense-any-frame.ckpt
  model.lr: 2.5e-4
