# Scenario wide-5km: the 2100 MHz / 30 % settings of 2100mhz-30pct on a 5 km x 5 km region
# (500 x 500 x 10 = 2.5 M cells of 10 m): the scaling case of issue 11 (docs/learning.md, "Scale").
# One mast at the centre: the take-off corner is 3.5 km away and in outage, so through the
# default ground link the operator hears nothing of a flight from there (not even its end):
# fly it with `sar-uav mission --scenario wide-5km --no-ground-link`.
# ROS 2 parameter file for every node (/**). Load it with `sar-uav ... --scenario wide-5km`
# or `ros2 run <pkg> <exe> --ros-args --params-file config/wide-5km.yaml`.
# Keys are documented (with units and accepted ranges) in docs/world.md and by the
# config dataclasses in sar_core; a key left out takes the dataclass default.
/**:
  ros__parameters:
    world:
      seed: 3                      # seeds terrain and obstacles (independent child streams)
      size_x_m: 5000.0             # east-west extent of the region, m (25 x the paper's 1 km^2)
      size_y_m: 5000.0             # north-south extent of the region, m
      max_altitude_m: 100.0        # ceiling of the flyable volume above z = 0, m (paper: 100 m)
      cell_size_m: 10.0            # edge of one cubic grid cell, m -> 500 x 500 x 10 cells
      terrain_relief_m: 20.0       # max - min height of the fractal terrain, m (0 = flat)
      terrain_roughness: 0.3       # 0 = smooth rolling hills ... 1 = rough (1 - Hurst exponent)
      dem_path: ""                 # .npy or .asc elevation grid; "" = seeded fractal terrain
      obstacle_density: 0.30       # fraction of ground columns carrying an obstacle column
      obstacle_min_height_m: 10.0  # obstacle heights above ground are uniform in [min, max], m;
      obstacle_max_height_m: 130.0 # above max_altitude_m a column cannot be overflown
      takeoff_xy_m: [50.0, 50.0]   # take-off point (x east, y north), m; its column stays free
      bs_xy_m: [2500.0, 2500.0]    # base-station site (x, y), m: the centre, as in the paper's region
      bs_antenna_height_m: 60.0    # base-station antenna height above the ground, m (paper: 60 m)
      min_agl_m: 0.0               # flight band above the local ground, m: the paper's flat 0-100 m
      max_agl_m: 100.0             # (ceiling max_altitude_m), so every free cell stays flyable
    radio:
      f_mhz: 2100.0           # carrier frequency of the scenario's band, MHz
      model: tr36777-uma-av   # TR 36.777 UMa-AV, LoS/NLoS from the geometric ray; paper mode: cost231-hata-clamped
      snr_threshold_db: 10.0  # a free cell with SNR below this is a coverage hole
      tx_power_dbm: 32.0      # base-station power per sector (calibrated, docs/radio.md)
      bandwidth_mhz: 10.0     # LTE channel (50 resource blocks)
      noise_figure_db: 9.0    # UAV receiver noise figure
      bs_downtilt_deg: 6.0    # electrical downtilt of the three TR 38.901 sector elements
      shadowing: true         # correlated log-normal shadowing with the model's sigma
      seed: 0                 # seed of the shadowing field
    # A corner-to-corner flight is about 1000 moves (500 + 500 cells): every step cap of the
    # 1 km^2 scenarios (1000 or less) would cut it, so they scale with the region.
    strategic:
      max_steps: 5000          # step cap of one training episode, moves
      rollout_max_steps: 10000 # step cap of a greedy flight, moves
      # A goal's table is trained in the corridor within 500 m of the line from the anchor
      # (take-off or re-plan cell) to the goal: a 5 km flight trains over a fifth of the cells,
      # and 20 000 episodes are enough there (docs/learning.md "Scale").
      corridor_margin_m: 500.0 # corridor half-width, m
      episodes: 20000          # training episodes per destination
      # The first setpoint waits for a quick first table only: 100 m corridor, 10 000 episodes
      # (about 0.4 s CPU for a 5 km flight), flown until the 500 m table replaces it.
      first_corridor_margin_m: 100.0 # first table's corridor half-width, m
      first_episodes: 10000    # first table's training episodes
    coverage:
      max_steps: 2000          # band table: step cap of one training episode, moves
      goal_max_steps: 2500     # goal table: step cap of one training episode, moves
      band_table_at_start: false # goal tables only serve proposals: no band table at start (2.5 M states)
      goal_corridor_margin_m: 500.0 # goal table in the corridor within 500 m of the flight's line, m
    mission:
      max_steps: 5000          # step cap of one flight, moves
    sim:
      max_climb_mps: 15.0     # the paper's vehicle: 15 m/s in every direction (Table I), so no move
      max_descent_mps: 15.0   # is slowed and the move costs are the move lengths (docs/world.md)
# The simulator alone (sim.link_loss_action is its own; the arbiter reads only the timeout): this
# single-site SNR scenario counts the link-loss failsafe (status, report, bench) but does not fly
# it, like the paper's three; with
# rtl (the default) a 5 s outage would end the flight (issue 13; docs/radio.md, the failsafe).
/**/uav_sim:
  ros__parameters:
    sim:
      link_loss_action: none  # rtl (the default) | hold | none
