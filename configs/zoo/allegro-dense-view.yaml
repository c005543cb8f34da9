# The Allegro's view reader (issue 27): the shipped dense model fine-tuned on the project's pinhole
# camera views given back in the root frame (configs/view-reader.yaml: perspective, range noise,
# mesh occlusion, farthest-point thinning; a quarter of the clouds complete), 4,000 steps at lr 5e-4
# on a fresh cosine. A camera's view is answered by the any-frame model's pose and this model's
# reading of the view moved into the root frame (shipped_joint_model with viewpoint origin). Judged
# on the joints of refined ray-cast and pinhole-sensor views (benchmarks/zoo.py); shipped as
# grippers/allegro/pretrained/dense-view.ckpt if better on both than the dense model reading them
# (shipped 2026-12-24: docs/pretrained.md).
configs: [configs/default.yaml, configs/long.yaml, configs/view-reader.yaml]
gripper: allegro
cloud: dense
frame: view
seed: 3
max_steps: 4000
priority: 5
options:
  model.init_from: grippers/allegro/pretrained/dense.ckpt
