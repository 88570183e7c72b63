# Ablation: GraspALL with no Luminance Response Library (Model-2); everything else as configs/graspall.yaml.
# python -m graspall.train --config configs/models/ablation_no_lrl.yaml --data data/cell --val data/cell_val --out runs/ablation_no_lrl
model:
  architecture: graspall
  depth_skips: true   # ablations of the shipped model
  use_lrl: false
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
