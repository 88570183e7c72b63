# The "real-like" target domain: what a real RGB-D camera in a real room changes, for measuring
# sim-to-real adaptation (python -m adapters.train) honestly without real captures.
#   python -m sim.generate --config configs/dataset_real_like.yaml --out data/real_like --workers 2
# Its own seed (no scene shared with data/migg); its labels are for evaluation only.
dataset:
  scenes: 160
  test_fraction: 0.25
  seed: 7
scene:
  # Fabrics the training sim never draws (melange, gingham, printed dots), in duller colours.
  fabric_patterns: [heather, gingham, dots, solid]
  fabric_saturation: [0.1, 0.6]
  fabric_value: [0.2, 0.85]
lighting:
  # Light placed low (windows, floor lamps) rather than overhead, warmer lamps at night.
  elevation_deg: [15.0, 45.0]
  bright_temperature_k: [4500.0, 6000.0]
  dark_temperature_k: [2200.0, 3000.0]
sensor:
  # Another camera: its white balance, a noisier, smaller sensor, a deeper black level.
  white_balance_k: 4800.0
  full_well_e: 2500.0
  read_noise_e: 6.0
  black_level: 0.02
  gamma: 2.4
optics:
  vignetting: 0.35
  blur_sigma_px: 0.7
  response: filmic
  white_balance_error: 0.06
  jpeg_quality: 75
depth_noise:
  # RealSense-like structured-light depth: range noise and holes at edges, on dark and oblique cloth.
  enabled: true
