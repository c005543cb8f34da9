# Polish a trained model: a short float32 fine-tune with larger batches and a small lr that
# decays to 0, started from the model's weights (--model.init_from). Long bf16 runs end with
# the bf16 rounding of every activation in their gradients; this measures whether the lowest
# errors (the paper's lowest error per batch) gain from a float32 finish (docs/training.md).
# gripper-cvae fit --config configs/default.yaml --config configs/long.yaml [--config configs/handprint.yaml] \
#     --config configs/polish.yaml --model.init_from grippers/allegro/pretrained/dense.ckpt
trainer:
  max_steps: 4000
  max_time: "00:04:00:00"      # a cap, not the budget
  precision: 32-true
model:
  lr: 1.0e-4
  lr_schedule: cosine
data:
  batch_size: 256
  batches_per_epoch: 500       # a validation every 500 steps
  # data.seed stays the model's own: it also lays out the clouds' slots (the cells each point is
  # drawn from), and a handprint model measured 35% worse on another seed's layout
