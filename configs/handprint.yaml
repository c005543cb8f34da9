# The handprint cloud kind; combine with another config: --config configs/default.yaml --config configs/handprint.yaml
data:
  cloud: handprint
