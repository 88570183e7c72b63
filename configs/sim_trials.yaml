# Closed-loop grasp trials (run_sim.py): the paper's protocol, 15 attempts per luminance bin,
# 3 rounds, each category into its own tub. Scenes hold 1-2 garments laid in the cell's pick
# area; the cell (rail, tubs, pick area) is described in docs/cell.md, its numbers below.
protocol:                # graspall/protocol.py: the same object run_real.py and the sim twin use
  bins: [[0, 40], [40, 80], [80, 120]]   # luminance (mean grey level)
  trials: 15             # attempts per bin and round
  rounds: 3
  attempts_per_scene: 2
  strategy: depth-optimal
  k: 50                  # candidate pixels of the depth-optimal search
  approach_height_m: 0.12
  retry_exclusion_m: 0.05
  clearance_m: 0.04      # depth-optimal candidates this far from other garments (0 = the paper's search)
  end_share: 0.0         # > 0: and off this share of the region's length at each end (off: no gain measured)
  on_top_margin_m: 0.0   # > 0: pass over a garment another lies on (nearer by this at their border) while one nothing lies on is seen
  on_top_enclosed_share: 0.0  # > 0: pass over a garment that rings another's outline on this share of it (the other lies on it)
  decision_radius_m: 0.06 # the basket: majority class of the grasped garment within this radius of the point
  closer_look_m: 0.0     # > 0: vote on a second segmentation of a window this wide around the point (off: measured worse)
  segmentation_turns: 8  # a learned segmenter averages over this many right-angle turns and mirrors of the frame
  lift_look_share: 0.85  # look again after the lift; this share of the lifted cloth naming another class renames the basket (0: off)
  lift_look_rise_m: 0.03 # cloth this much nearer the camera than the scene lay counts as lifted
  lift_look_min_px: 20   # pixels of lifted cloth the renaming needs
  set_down_share: 0.0    # > 0: a second class of this share of the lifted cloth means two garments came up: set them down, pick the one that came along
seed: 10000
settle_after_place_s: 0.6
rest:                    # while a garment moves, resting ones clear of it leave the simulation (docs/pybullet_cloth.md)
  park: true
  clearance_m: 0.1       # woken when the moving cloth's bounding box comes this near; parked beyond twice this
  check_every_s: 0.02
rail:
  travel_m: [-1.3, 1.3]  # carriage range along the furniture edge (cell y)
  speed_mps: 1.2
  centre_along_edge_m: {sofa: 0.0, bed: 0.6}   # the bed's row keeps clear of its headboard wall
arm:
  standoff_m: 0.05            # rail line in front of the furniture edge
  speed_scale: 0.8            # of the controller's joint speed limits (faster whips held cloth apart)
  lower_speed_scale: 0.5      # while lowering a garment into its tub
  swing_settle_s: 0.4         # still over the tub before lowering
  base_above_surface_m: 0.1   # pedestal: arm base above the seat or mattress
  lift_height_m: 0.15
  carry_height_m: 0.6         # TCP above the base while carrying (gripper level)
  carry_radius_m: 0.25
pick_area:                    # cell frame, from the middle of the furniture edge
  reach_m: [0.2, 0.43]        # served: in front of the rail
  across_m: [-0.6, 0.6]       # served: along the edge
  height_m: [-0.04, 0.25]     # served: above the surface
  drop_reach_m: [0.27, 0.36]  # garments are laid with their centres here
  drop_across_m: [-0.4, 0.4]
baskets:
  width_m: 0.28               # along the row, for a category widths_m does not name
  widths_m: {top: 0.42, trousers: 0.42, skirt: 0.42, scarf: 0.36, tie: 0.28, brief: 0.22, sock: 0.2, glove: 0.2, hat: 0.22}
  depth_m: 0.5                # away from the rail: the near wall 0.11 m behind it, clear of cloth trailing back (docs/cell.md)
  height_m: 0.32
  gap_m: 0.02
  row_offset_m: 0.36          # tub centres behind the rail
  floor_below_base_m: 0.45
  release_above_floor_m: 0.1
  lower_start_far_m: 0.1       # the swing ends this far from the tub's middle towards its far side
  lower_end_far_m: 0.05        # the gripper opens here (negative: the near side): draped cloth is not slid out
world:
  scene:
    garments_min: 1
    garments_max: 2
    fold_probability: 0.9
    stacked_fall_s: 0.5          # garments that start stacked fall this long at finer steps: cloth stepped
    stacked_fall_substeps: 8     # at the full step passed through cloth on most such landings (docs/pybullet_cloth.md)
    reject_crossing_cloth: true  # a settled layout whose cloths still cross is laid again
    # Mesh edges this many times each category's own (sim/garments.py): about half the vertices and
    # 2.4 times faster cloth (docs/pybullet_cloth.md, "Coarser meshes"); the tie keeps its own, since
    # a tie meshed coarser than its narrow end hangs stiff and lands only in part.
    mesh_spacing_scale: {top: 1.5, trousers: 1.5, brief: 1.5, skirt: 1.5, sock: 1.5, glove: 1.5, hat: 1.5, scarf: 1.5}
  camera:                # a RealSense D455-class colour camera: the central 65 x 65 deg square of its
    size: 256            # 90 x 65 deg view, mounted 1.6 m above the floor (1.0-1.2 m over the seat or
    fov_deg: 65.0        # mattress) over the pick area's middle: a 1.3-1.5 m square, ~5.5 mm per pixel
    height_m: 1.6
