# Three-stage sim-to-real adaptation (python -m adapters.train), the reference recipe:
#   python -m adapters.train --config configs/adapt.yaml --source data/cell --target data/real_like_target \
#       --target-labels data/real_like_val_frames --init checkpoints/graspall.pt --out runs/adapt
# Every key is optional; the values are the code defaults (adapters/config.py) written out.
depth:
  enhance: true          # TSD-En on every depth frame (source, target, and the adapted model in use)
fda:
  L: 0.01                # b = floor(min(h, w) * L); 0.05 and 0.09 are the other bands
  match_luminance: true  # restyle each source frame with a target frame of about its luminance
  match_window: 8
entropy:
  ita: 2.0
pseudo:
  percentile: 66.0
  cap: 0.9
  band_models: []        # e.g. the three bands' stage-'mixed' checkpoints, averaged (MBT)
stages:
  synthetic:             # FDA-restyled source only
    steps: 300
    lr: 0.0003
    source_weight: 1.0
  mixed:                 # + entropy minimisation on unlabelled target frames
    steps: 300
    lr: 0.0003
    source_weight: 1.0
    entropy_weight: 0.005
  real:                  # + cross-entropy on the target's confident pseudo-labels
    steps: 300
    lr: 0.0002
    source_weight: 1.0
    entropy_weight: 0.005
    pseudo_weight: 1.0
train:
  batch_size: 12
  target_batch_size: 12
  weight_decay: 0.0005
  seed: 0
  checkpoint_every: 100
  log_every: 25
  flip: true
  threads: 2
