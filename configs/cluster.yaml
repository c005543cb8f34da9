# The cluster cloud kind; combine with another config: --config configs/default.yaml --config configs/cluster.yaml
data:
  cloud: cluster
