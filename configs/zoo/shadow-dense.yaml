# The Shadow Hand's dense model: the shipped Allegro models' long recipe (more capacity, a cosine
# over the whole budget), trained across sessions (docs/training.md, "The model zoo").
configs: [configs/default.yaml, configs/long.yaml]
gripper: shadow
cloud: dense
seed: 0
max_steps: 120000
priority: 1
