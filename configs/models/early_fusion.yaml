# Baseline: early-fusion segmentation network, trained like GraspALL (same data, steps, batch, seed).
# python -m graspall.train --config configs/models/early_fusion.yaml --data data/cell --val data/cell_val --out runs/early_fusion
model:
  architecture: early-fusion
  input_size: 128
  width: 20    # 20 makes it about as large as GraspALL at inference (~0.47 M parameters)
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
