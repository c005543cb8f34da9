# The shipped Allegro models (docs/pretrained.md): more capacity and a longer, step-bounded budget
# than the default, trained on one CPU thread each (the dense and handprint ones then resumed to
# 90,000 steps: docs/training.md, "A longer budget"). Combine with the default and a cloud kind:
# gripper-cvae fit --config configs/default.yaml --config configs/long.yaml [--config configs/handprint.yaml]
# Per-point widths 64-128 and a 384-wide decoder answer in about 0.23 ms at batch 1 (docs/training.md).
trainer:
  max_steps: 45000
  max_time: "00:02:30:00"      # a cap, not the budget
model:
  point_widths: [64, 128]
  decoder_widths: [384, 384]
  lr_schedule: cosine          # from lr to 0 over max_steps: a long run's plateau rule decays too early
data:
  batches_per_epoch: 1000      # a validation every 1,000 steps
