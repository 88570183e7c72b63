# Ablation: GraspALL with no spectral consistency loss L_sc (Model-4); everything else as configs/graspall.yaml.
# python -m graspall.train --config configs/models/ablation_no_lsc.yaml --data data/cell --val data/cell_val --out runs/ablation_no_lsc
model:
  architecture: graspall
  depth_skips: true   # ablations of the shipped model
  w_sc: 0.0
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
