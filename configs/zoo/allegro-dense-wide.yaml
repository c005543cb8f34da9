# The Allegro's dense model, wider (issue 28: Table I ahead of the paper in every cell): the shipped
# model (per-point widths 64-128, decoder 384-384, 90,000 steps) is behind the paper on the dense
# cloud's lowest error per batch, 0.029 against 0.022 rad and 1.354 against 1.331 mm
# (docs/pretrained.md). The network that took the Shadow's dense model from 0.0754 to 0.0667 rad
# of validation by step 81,000 (shadow-dense-wide): a third per-point layer (64-128-256) and a
# 512-512 decoder, from scratch, 120,000 steps of the long recipe's cosine; about 9 steps a second
# on one thread of the AMD EPYC with bf16 units, so about 3.7 CPU-hours. Judged as any root-frame
# recipe (evenly spread and area-uniform clouds); shipped as grippers/allegro/pretrained/dense.ckpt
# if better on both.
configs: [configs/default.yaml, configs/long.yaml]
gripper: allegro
cloud: dense
seed: 5
max_steps: 120000
priority: 12
options:
  model.point_widths: [64, 128, 256]
  model.decoder_widths: [512, 512]
