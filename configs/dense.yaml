# The dense cloud kind; combine with another config: --config configs/default.yaml --config configs/dense.yaml
data:
  cloud: dense
