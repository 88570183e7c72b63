# Closed-loop grasp trials (run_sim.py) in the real-like domain: the protocol, cell and camera mount
# of configs/sim_trials.yaml, seen through another camera's sensor and pipeline, in another room's
# light, on fabrics the training sim never draws (the world configs/dataset_real_like.yaml renders),
# to show grasp success before and after adaptation:
#   python run_sim.py --config configs/sim_trials_real_like.yaml --perception checkpoints/graspall.pt   # the model graspall_real_like.pt was adapted from
#   python run_sim.py --config configs/sim_trials_real_like.yaml --perception checkpoints/graspall_real_like.pt
protocol:
  bins: [[0, 40], [40, 80], [80, 120]]
  trials: 15
  rounds: 3
  attempts_per_scene: 2
  strategy: depth-optimal
  k: 50
seed: 10000
world:
  scene:
    garments_min: 1
    garments_max: 2
    fold_probability: 0.9
    # the cell's cloth meshes (configs/sim_trials.yaml): the same world, seen through another camera
    mesh_spacing_scale: {top: 1.5, trousers: 1.5, brief: 1.5, skirt: 1.5, sock: 1.5, glove: 1.5, hat: 1.5, scarf: 1.5}
    fabric_patterns: [heather, gingham, dots, solid]
    fabric_saturation: [0.1, 0.6]
    fabric_value: [0.2, 0.85]
  camera:                # the cell's mount and field of view (configs/sim_trials.yaml): a lab copying the
    size: 256            # cell copies where its camera hangs; what differs is the sensor and its pipeline
    fov_deg: 65.0
    height_m: 1.6
  lighting:
    elevation_deg: [15.0, 45.0]
    bright_temperature_k: [4500.0, 6000.0]
    dark_temperature_k: [2200.0, 3000.0]
  sensor:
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
    enabled: true
