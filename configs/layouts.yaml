# Fine-tune a trained model on clouds from several cell layouts, so that it reads clouds laid out
# by other samplers (docs/training.md, "Clouds from other samplers"): the shipped handprint and
# cluster models lost 34% and 151% on another seed's cells (benchmarks/cloud_spread.py).
# gripper-cvae fit --config configs/default.yaml --config configs/long.yaml --config configs/handprint.yaml \
#     --config configs/layouts.yaml --model.init_from grippers/allegro/pretrained/handprint.ckpt
trainer:
  max_steps: 10000
  max_time: "00:04:00:00"      # a cap, not the budget
model:
  lr: 5.0e-4
  lr_schedule: cosine
data:
  layouts: 8                   # the seed's own cells and 7 others, one drawn per batch
  batches_per_epoch: 1000
