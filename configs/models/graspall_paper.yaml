# GraspALL as the paper describes it (checkpoints/graspall_paper.pt): depth enters only at the H/16 bottleneck.
#   python -m graspall.train --config configs/models/graspall_paper.yaml --data data/cell --val data/cell_val --out runs/graspall_paper
# Every key is optional; the values are the code defaults (graspall/model/config.py) written out.
model:
  architecture: graspall
  input_size: 128        # frames are resized to this for the network; masks come back at frame size
  width: 16
  plc: learned           # learned | none (ablation Model-1) | histogram-mean
  curves: 12             # N
  curve_points: 256      # R
  temperature: 0.02
  curve_init: ladder
  ema_alpha: 0.05
  library_size: 8
  use_lrl: true
  use_srl: true
  structure_source: library+live
  depth_skips: false     # the paper's model: no depth in the decoder's skips
  w_ce: 1.0
  w_align: 1.0
  w_sc: 0.1
  w_bce: 0.5
  w_retinex: 0.5
train:
  steps: 3000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
