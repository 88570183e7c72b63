# Ablation: GraspALL with one fixed slot in place of the PLC (the paper's Model-1); everything else as configs/graspall.yaml.
# python -m graspall.train --config configs/models/ablation_no_plc.yaml --data data/cell --val data/cell_val --out runs/ablation_no_plc
model:
  architecture: graspall
  depth_skips: true   # ablations of the shipped model
  plc: none
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
