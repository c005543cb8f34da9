# Clouds from other samplers: 8 cell layouts and a quarter of the clouds area-uniform, on a
# longer cosine. How the layout fine-tunes of configs/layouts.yaml were continued (resumed from
# their 10,000-step last.ckpt: docs/training.md, "Clouds from other samplers"):
# gripper-cvae fit --config configs/default.yaml --config configs/long.yaml --config configs/handprint.yaml \
#     --config configs/other-samplers.yaml --ckpt_path outputs/layouts/handprint/version_0/checkpoints/last.ckpt
trainer:
  max_steps: 40000
  max_time: "00:12:00:00"      # a cap, not the budget (raised with max_steps: the schedule reads both)
model:
  lr: 5.0e-4
  lr_schedule: cosine
data:
  layouts: 8
  uniform_share: 0.25          # area-uniform points anywhere on each slot's link, as trimesh or a sensor gives
  batches_per_epoch: 1000
