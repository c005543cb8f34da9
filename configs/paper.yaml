# The paper's full setup (Mérand et al.): fixed M = 30,000 collision-free pairs, 80/20 split,
# Fully Dense 512-point clouds, 4000 epochs at batch 500, Adam lr 1e-4, sigmoid beta from
# 1e-4 to 1.0 over epochs 50-100. About 2 GPU-hours on an RTX 4090 in the paper.
# gripper-cvae fit --config configs/paper.yaml
gripper: allegro
trainer:
  max_epochs: 4000
model:
  point_widths: [64, 128, 256]
  joint_widths: [128, 128]
  decoder_widths: [256, 256]
  latent_dim: 32
  lr: 1.0e-4
data:
  cloud: dense
  num_points: 512
  batch_size: 500
  num_samples: 30000
  holdout_fraction: 0.2
beta:
  mode: sigmoid
  unit: epoch
  start: 1.0e-4
  end: 1.0
  ramp_start: 50
  ramp_end: 100
