# Scenario uma-7site-2km: a cellular network of 7 sites / 21 sectors (3GPP urban macro, inter-site
# distance 500 m) on a 2 km x 2 km region: interference, not noise, limits the link (issue 13).
# The grid is 100 x 100 x 10 cells of 20 m up to 200 m: the shape of the default grid.
# ROS 2 parameter file for every node (/**). Load it with `sar-uav ... --scenario uma-7site-2km`.
# The network (sites, sectors, power, carrier) is the CSV of radio.sites_file; docs/radio.md
# ("Networks") explains the model, its sources and the measured outage shares.
/**:
  ros__parameters:
    world:
      seed: 7                      # seeds the obstacles (the terrain is flat)
      size_x_m: 2000.0             # east-west extent of the region, m
      size_y_m: 2000.0             # north-south extent of the region, m
      max_altitude_m: 200.0        # ceiling of the flyable volume, m (TR 36.777 evaluates UAVs up to 300 m)
      cell_size_m: 20.0            # edge of one cubic grid cell, m -> 100 x 100 x 10 cells
      terrain_relief_m: 0.0        # flat ground, as in the 3GPP UMa layout
      obstacle_density: 0.20       # fraction of ground columns carrying a building
      obstacle_min_height_m: 12.0  # buildings of 4-8 floors of 3 m (TR 38.901 Table 7.2-1, UMa UT
      obstacle_max_height_m: 24.0  # heights), all below the 25 m masts: the sites stand above the roofs
      takeoff_xy_m: [50.0, 50.0]   # take-off point (x east, y north), m; its column stays free
      bs_xy_m: [1000.0, 1000.0]    # the central site S0 (its column stays free)
      bs_antenna_height_m: 25.0    # UMa antenna height (TR 36.777 / TR 38.901 UMa: 25 m)
      min_agl_m: 0.0               # flight band above the local ground, m: the whole 0-200 m volume
      max_agl_m: 200.0             # (flat ground: the ceiling max_altitude_m is the band's top)
    radio:
      sites_file: sites/uma-7site-2km.csv  # 7 sites x 3 sectors, 46 dBm, 2100 MHz, 12 deg tilt
      f_mhz: 2100.0           # the network's carrier (the single-site map of nodes without the network)
      tx_power_dbm: 46.0      # per sector, as in the sites file (TR 36.777 / TR 36.814 macro, 10 MHz)
      bs_downtilt_deg: 12.0   # as in the sites file
      model: tr36777-uma-av   # TR 36.777 UMa-AV, LoS/NLoS from the geometric ray
      bandwidth_mhz: 10.0     # LTE channel (50 resource blocks), every carrier
      noise_figure_db: 9.0    # UAV receiver noise figure
      load_factor: 0.5        # co-channel interference at 50 % resource utilisation (docs/radio.md)
      sinr_threshold_db: -6.0 # outage below this SINR (docs/radio.md)
      snr_threshold_db: 10.0  # the paper's SNR threshold (single-site map)
      shadowing: true         # correlated log-normal shadowing, per site (inter-site correlation 0.5)
      seed: 0                 # seed of the shadowing fields
    sim:
      max_climb_mps: 15.0     # the paper's vehicle: 15 m/s in every direction (Table I), so no move
      max_descent_mps: 15.0   # is slowed and the move costs are the move lengths (docs/world.md)
