# A small scenario for tests and quick experiments: 12 SNs, 2 UAVs, 200 m x 200 m.
defaults:
  - base_scenario
  - _self_

# preset name, written into run directories
name: small
# number of sensor nodes
n_sn: 12
# number of UAVs
n_uav: 2
# side of the square monitor area in metres
area_size: 200.0
