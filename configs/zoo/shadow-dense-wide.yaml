# The Shadow Hand's dense model, wider (issue 28: every hand within 0.15 of its mid-range guess):
# two runs of the long recipe's network (per-point widths 64-128, decoder 384-384; 240,000 steps,
# about 6 CPU-hours) took the Shadow's 22 joints to 0.077 rad, 0.23 of its mid-range guess, the
# second run gaining 0.003 rad: more steps of that network no longer pay. This run gives it a third
# per-point layer (64-128-256) and a 512-512 decoder, from scratch (other shapes: init_from cannot
# start it), 120,000 steps of the long recipe's cosine; about 4.7 steps a second on one thread of
# the AMD EPYC (300 steps in 84 s, start-up included), so about 7 CPU-hours. Judged as any
# root-frame recipe (evenly spread and area-uniform clouds); shipped as
# grippers/shadow/pretrained/dense.ckpt if better on both.
configs: [configs/default.yaml, configs/long.yaml]
gripper: shadow
cloud: dense
seed: 2
max_steps: 120000
priority: 10
options:
  model.point_widths: [64, 128, 256]
  model.decoder_widths: [512, 512]
