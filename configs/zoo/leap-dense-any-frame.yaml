# The leap any-frame model (the pose with the joints, clouds in a camera's frame): the shipped
# Allegro any-frame recipe (configs/any-frame.yaml) over a longer budget; shipped as
# grippers/leap/pretrained/dense-any-frame.ckpt, paired with the dense model for the joints.
configs: [configs/default.yaml, configs/any-frame.yaml]
gripper: leap
cloud: dense
frame: any
seed: 0
max_steps: 60000
priority: 5
