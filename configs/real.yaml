# The ZeroMQ bridge (python -m real.server, python run_real.py). Every key is optional; the
# values are the code defaults (real/config.py) written out.
server:
  bind: tcp://127.0.0.1:5555     # tcp://0.0.0.0:5555 to serve the lab network
  keys: ~/.graspall/server_keys  # created on first start, with an empty allowed_clients/
  insecure: false                # plain TCP only when asked for
  heartbeat_timeout_s: 0.25      # watchdog: stop the arm when its client is silent this long in motion
  log: runs/real_server.log
safety:                          # cell frame (docs/cell.md), metres; enforced by the server whatever a client sends
  workspace_min_m: [0.10, -1.40, -0.45]
  workspace_max_m: [0.70, 1.40, 0.50]
  rail_travel_m: [-1.3, 1.3]     # carriage range the rail may use (the sim twin's and a real rail's)
  approach_height_m: [0.02, 0.30]
  max_step_m: 3.0                # farthest one command may move the TCP (the rail included)
  joint_limits_deg: [178, 130, 135, 178, 128, 360]
  max_speed_percent: 50
driver:
  name: sim                      # sim (the PyBullet twin) | realman (RM65-B + RealSense)
  sim:
    trials: configs/sim_trials.yaml
    realtime: false              # true: move at the real arm's pace (rehearse stops and the watchdog)
    trials_per_bin: null         # overrides of the trials file, as run_sim.py --trials / --rounds / --seed
    rounds: null
    seed: null
  realman:
    ip: 192.168.1.18
    port: 8080
    speed_percent: 20
    approach_speed_percent: 10
    gripper_speed: 500
    gripper_force: 300
    gripper_timeout_s: 3.0
    home_joints_deg: [0, 15, 85, 0, 80, 0]
    tool_down_rpy: [3.14159, 0, 0]
    lift_height_m: 0.25
    grasp_depth_m: 0.01
    tool_frame: ""               # controller tool frame of the gripper, selected at connect
    baskets: {}                  # name: [x, y, z] middle of that tub's floor (cell frame), one per category
    carry_height_m: 0.6          # TCP over the tub floor while carrying over it
    release_above_floor_m: 0.1   # TCP over the tub floor when the gripper opens (the garment rests there)
    raise_before_carry_m: 0.1    # straight up from the lift before the carriage rides to the tub
    rail:                        # the linear track under the pedestal (docs/cell.md); travel [0, 0] = fixed base
      travel_m: [0.0, 0.0]
      units_per_m: 0.0           # the controller's extension-axis units per metre (required with a rail)
      speed_percent: 20
  camera:
    driver: realsense
    width: 640
    height: 480
    fps: 30
    extrinsics: configs/camera_extrinsics.yaml
    warmup_frames: 15
client:
  timeout_s: 5.0
  motion_timeout_s: 180.0
  scene_timeout_s: 60.0          # the sim twin's next scene: it drops and settles cloth before it answers
  heartbeat_s: 0.05              # at most a third of server.heartbeat_timeout_s
  server_lost_s: 2.0
protocol:                        # a real cell's trial protocol (graspall/protocol.py); the sim twin sends its own
  bins: [[0, 40], [40, 80], [80, 120]]
  strategy: depth-optimal
  k: 50
  approach_height_m: 0.12
  retry_exclusion_m: 0.05
  clearance_m: 0.04
  end_share: 0.0
  on_top_margin_m: 0.0
  on_top_enclosed_share: 0.0
  decision_radius_m: 0.06
  closer_look_m: 0.0
  segmentation_turns: 8
  lift_look_share: 0.85          # the look after the lift (a second frame while the arm holds the cloth)
  lift_look_rise_m: 0.03
  lift_look_min_px: 20
  set_down_share: 0.0            # > 0: a second class of this share of the lifted cloth: set down, pick again
cell:
  attempts: 10                   # attempts on a real cell per run (run_real.py --attempts)
