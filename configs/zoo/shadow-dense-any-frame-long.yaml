# The Shadow's any-frame model, trained on (issue 28: any-frame Shadow): the first run
# (shadow-dense-any-frame, 60,000 steps, 1.12 CPU-hours) reads 5.1 degrees mean rotation on
# complete clouds and 22.4 on its sensor's views (the zoo's judge), against the goal of 0.5
# degrees refined. This run starts from those weights (the Shadow any-frame model shipped at
# commit ebcd924) for 60,000 steps more at half the learning rate, a fresh cosine, on the same
# clouds. Judged as any any-frame recipe; shipped as grippers/shadow/pretrained/dense-any-frame.ckpt
# if better on both.
configs: [configs/default.yaml, configs/any-frame.yaml]
gripper: shadow
cloud: dense
frame: any
seed: 1
max_steps: 60000
priority: 4
options:
  model.init_from: grippers/shadow/pretrained/dense-any-frame.ckpt
  model.lr: 1.0e-3
