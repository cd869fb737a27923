# The paper's scenario (arXiv 2502.09038, Sec. IV): 60 SNs, 4 UAVs, 400 m x 400 m.
# Every other field keeps the MODEL.md default of marl_uav.core.config.ScenarioConfig.
defaults:
  - base_scenario
  - _self_

# preset name, written into run directories
name: paper
# number of sensor nodes
n_sn: 60
# number of UAVs (agents uav_0 .. uav_{n_uav-1})
n_uav: 4
# side of the square monitor area in metres
area_size: 400.0
