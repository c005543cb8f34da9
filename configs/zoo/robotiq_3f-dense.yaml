# The Robotiq 3-Finger's dense model: the long recipe, to bring it within 0.15 of its mid-range guess.
configs: [configs/default.yaml, configs/long.yaml]
gripper: robotiq_3f
cloud: dense
seed: 0
max_steps: 60000
priority: 6
