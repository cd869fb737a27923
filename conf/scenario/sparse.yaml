# The paper scenario with a shorter DPAM radius (r_c = 70 m): UAVs must move more to cover SNs.
defaults:
  - base_scenario
  - _self_

# preset name, written into run directories
name: sparse
# number of sensor nodes
n_sn: 60
# number of UAVs
n_uav: 4
# side of the square monitor area in metres
area_size: 400.0
# DPAM association radius (horizontal) in metres
comm_radius: 70.0
