# The LEAP hand's dense model, trained on (issue 28: every hand within 0.15 of its mid-range
# guess): the first run (leap-dense, 120,000 steps of the long recipe) reads 0.229 rad, 0.38 of
# its mid-range guess (docs/grippers.md). The Shadow's second run (shadow-dense-long: from its
# first run's weights, 120,000 steps more at half the learning rate) took the Shadow from 0.080 to
# 0.077 rad; this run does the same for the LEAP. It starts from the shipped
# grippers/leap/pretrained/dense.ckpt, a fresh cosine, on the same clouds. Judged as any
# root-frame recipe (evenly spread and area-uniform clouds); shipped as
# grippers/leap/pretrained/dense.ckpt if better on both.
configs: [configs/default.yaml, configs/long.yaml]
gripper: leap
cloud: dense
seed: 1
max_steps: 120000
priority: 8
options:
  model.init_from: grippers/leap/pretrained/dense.ckpt
  model.lr: 1.0e-3
