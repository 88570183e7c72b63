# Ablation: GraspALL with the histogram-mean luminance index in place of the PLC; everything else as configs/graspall.yaml.
# python -m graspall.train --config configs/models/ablation_histogram_mean.yaml --data data/cell --val data/cell_val --out runs/ablation_histogram_mean
model:
  architecture: graspall
  depth_skips: true   # ablations of the shipped model
  plc: histogram-mean
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
