# Scenario 1800mhz-15pct: 1800 MHz band, 15 % obstacle columns: the paper's middle scenario.
# ROS 2 parameter file for every node (/**). Load it with `sar-uav ... --scenario 1800mhz-15pct`
# or `ros2 run <pkg> <exe> --ros-args --params-file config/1800mhz-15pct.yaml`.
# Keys are documented (with units and accepted ranges) in docs/world.md and by the
# config dataclasses in sar_core; a key left out takes the dataclass default.
/**:
  ros__parameters:
    world:
      seed: 2                      # seeds terrain and obstacles (independent child streams)
      size_x_m: 1000.0             # east-west extent of the region, m (paper: 1 km^2)
      size_y_m: 1000.0             # north-south extent of the region, m
      max_altitude_m: 100.0        # ceiling of the flyable volume above z = 0, m (paper: 100 m)
      cell_size_m: 10.0            # edge of one cubic grid cell, m -> 100 x 100 x 10 cells
      terrain_relief_m: 20.0       # max - min height of the fractal terrain, m (0 = flat)
      terrain_roughness: 0.3       # 0 = smooth rolling hills ... 1 = rough (1 - Hurst exponent)
      dem_path: ""                 # .npy or .asc elevation grid; "" = seeded fractal terrain
      obstacle_density: 0.15       # fraction of ground columns carrying an obstacle column
      obstacle_min_height_m: 10.0  # obstacle heights above ground are uniform in [min, max], m;
      obstacle_max_height_m: 130.0 # above max_altitude_m a column cannot be overflown
      takeoff_xy_m: [50.0, 50.0]   # take-off point (x east, y north), m; its column stays free
      bs_xy_m: [500.0, 500.0]      # base-station site (x, y), m; its column stays free
      bs_antenna_height_m: 60.0    # base-station antenna height above the ground, m (paper: 60 m)
      min_agl_m: 0.0               # flight band above the local ground, m: the paper's flat 0-100 m
      max_agl_m: 100.0             # (ceiling max_altitude_m), so every free cell stays flyable
    radio:
      f_mhz: 1800.0           # carrier frequency of the scenario's band, MHz
      model: tr36777-uma-av   # TR 36.777 UMa-AV, LoS/NLoS from the geometric ray; paper mode: cost231-hata-clamped
      snr_threshold_db: 10.0  # a free cell with SNR below this is a coverage hole
      tx_power_dbm: 32.0      # base-station power per sector (calibrated, docs/radio.md)
      bandwidth_mhz: 10.0     # LTE channel (50 resource blocks)
      noise_figure_db: 9.0    # UAV receiver noise figure
      bs_downtilt_deg: 6.0    # electrical downtilt of the three TR 38.901 sector elements
      shadowing: true         # correlated log-normal shadowing with the model's sigma
      seed: 0                 # seed of the shadowing field
    sim:
      max_climb_mps: 15.0     # the paper's vehicle: 15 m/s in every direction (Table I), so no move
      max_descent_mps: 15.0   # is slowed and the move costs are the move lengths (docs/world.md)
# The simulator alone (no agent declares sim.link_loss_action): the paper's flights count the
# link-loss failsafe (status, report, bench paper) but do not fly it, so they stay as they were.
/**/uav_sim:
  ros__parameters:
    sim:
      link_loss_action: none  # rtl (the default) | hold | none; docs/radio.md, the failsafe
