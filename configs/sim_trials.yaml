# Closed-loop grasp trials (run_sim.py): the paper's protocol, 15 attempts per luminance bin,
# 3 rounds, each category into its own basket. Scenes hold 1-2 garments dropped on a patch
# of the seat or mattress the RM65-B can reach top-down.
trials: 15
rounds: 3
bins: [[0, 40], [40, 80], [80, 120]]
attempts_per_scene: 2
strategy: depth-optimal
k: 50
seed: 10000
world:
  scene:
    garments_min: 1
    garments_max: 2
    fold_probability: 0.9
  camera:
    size: 256
