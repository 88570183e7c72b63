# Baseline: two-stream segmentation network, trained like GraspALL (same data, steps, batch, seed).
# python -m graspall.train --config configs/models/two_stream.yaml --data data/cell --val data/cell_val --out runs/two_stream
model:
  architecture: two-stream
  input_size: 128
  width: 16    # two full encoders at 16 match GraspALL's inference size (~0.47 M parameters)
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
