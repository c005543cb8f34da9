# Default: a useful Allegro model on a 2-core CPU (on-the-fly data), bounded by steps with a
# fixed seed so that its figure does not depend on the machine's load (docs/training.md):
# 21,000 steps took 15 minutes on one thread of an AMD EPYC (docs/training.md); max_time only caps it.
# gripper-cvae fit --config configs/default.yaml
gripper: allegro
seed_everything: 0
trainer:
  max_steps: 21000
  max_time: "00:01:00:00"      # a cap for slow machines, not the budget
  # precision: unset, so the hardware's fastest (gripper_cvae/precision.py, printed at start): bf16
  # autocast on GPUs and CPUs with AVX512-BF16 or AMX units, float32 elsewhere (4.3x faster there)
  val_check_interval: 1.0
  log_every_n_steps: 10
model:
  point_widths: [32, 64]       # narrow per-point layers: the per-point work is most of the cost
  shared_pointnet: true        # one PointNet serves encoder and decoder (measured in docs/training.md)
  joint_widths: [128, 128]
  decoder_widths: [256, 256]
  latent_dim: 16
  lr: 2.0e-3
  lr_schedule: plateau         # halve the lr after lr_patience validations without a better val/joint_rad
  lr_patience: 3               # (cosine over the budget measured no better: docs/training.md)
  best_of: 8
data:
  cloud: dense
  num_points: 512
  batch_size: 64
  batches_per_epoch: 300
  val_size: 2000
  test_size: 2000
  seed: 0
# beta = 1 from the start: with a small beta early on (the paper's 1e-4), the encoder passes the
# joints to the decoder through z and the prior-mean (z = 0) answer stays near the mean pose
# (measured in docs/training.md); the paper's sigmoid is in configs/paper.yaml.
beta:
  mode: constant
  end: 1.0
