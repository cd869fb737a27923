# A large scenario: 200 SNs, 8 UAVs, 800 m x 800 m.
defaults:
  - base_scenario
  - _self_

# preset name, written into run directories
name: large
# number of sensor nodes
n_sn: 200
# number of UAVs
n_uav: 8
# side of the square monitor area in metres
area_size: 800.0
