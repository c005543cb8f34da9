# The LEAP-type hand's dense model: the shipped Allegro models' long recipe, trained across
# sessions (docs/training.md, "The model zoo"). Its thumb twins are ambiguous from a cloud
# (docs/grippers.md): the latent is meant to carry that; the per-joint table follows the run.
configs: [configs/default.yaml, configs/long.yaml]
gripper: leap
cloud: dense
seed: 0
max_steps: 120000
priority: 2
