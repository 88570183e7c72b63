# GraspALL as shipped (checkpoints/graspall.pt), trained then its batch-norm statistics recomputed:
#   python -m graspall.train --config configs/graspall.yaml --data data/cell --val data/cell_val --out runs/cell1900_graspall_12000
#   python -m graspall.recalibrate --checkpoint runs/cell1900_graspall_12000/model.pt --data data/cell --out checkpoints/graspall.pt
# The paper's model plus one change of ours, depth_skips (configs/models/graspall_paper.yaml is the paper's as written).
# Every key is optional; the values are the code defaults (graspall/model/config.py) written out,
# except depth_skips (off in the code, so checkpoints of the paper's model load as they were) and steps
# (12000, twice the code's 6000: the longer schedule measured in the README, "Twice the schedule pays").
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
  depth_skips: true      # ours: the depth encoder's H/2..H/8 stages feed the decoder's skips (+8.3 mIoU)
  w_ce: 1.0
  w_align: 1.0
  w_sc: 0.1
  w_bce: 0.5
  w_retinex: 0.5
train:
  steps: 12000
  batch_size: 16
  lr: 0.002
  seed: 0
  checkpoint_every: 250
  log_every: 25
  transpose: true       # with the flips: all 8 right-angle turns and mirrors (sofa and bed frames differ by 90 deg)
