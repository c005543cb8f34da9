# The Shadow Hand's dense model, trained on (issue 28: every hand within 0.15 of its mid-range
# guess): the first run (shadow-dense, 120,000 steps of the long recipe) reads 0.080 rad, 0.24 of
# its mid-range guess (docs/grippers.md). This run starts from those weights (the shipped
# grippers/shadow/pretrained/dense.ckpt) for 120,000 steps more at half the learning rate, a fresh
# cosine, on the same clouds. Judged as any root-frame recipe (evenly spread and area-uniform
# clouds); shipped as grippers/shadow/pretrained/dense.ckpt if better on both.
configs: [configs/default.yaml, configs/long.yaml]
gripper: shadow
cloud: dense
seed: 1
max_steps: 120000
priority: 6
options:
  model.init_from: grippers/shadow/pretrained/dense.ckpt
  model.lr: 1.0e-3
