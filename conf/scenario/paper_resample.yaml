# The paper scenario with a new SN layout every episode: how to train a policy for any
# sensor field (with model.obs_encoder=set it also runs at other SN and UAV counts;
# docs/generalisation.md). Evaluation episodes draw their layouts the same way.
defaults:
  - base_scenario
  - _self_

# preset name, written into run directories
name: paper_resample
# number of sensor nodes
n_sn: 60
# number of UAVs
n_uav: 4
# side of the square monitor area in metres
area_size: 400.0
# a fresh uniform SN layout at every reset (layout_seed then seeds only the first one)
resample_sns: true
