"""Every TensorDict key of the project, in one place.

The env writes the first block (the keys of TorchRL's ``PettingZooWrapper``, see
``torchrl_env``); the training env's transforms, the collector and the replay buffer the
second; the networks and the losses the third. A transition's next values sit under
TorchRL's own ``"next"`` (``("next", *REWARD)``).
"""

from __future__ import annotations

# The agents' group: per-agent entries are (*batch, n_uav, ...).
GROUP = "uav"

# ---------------------------------------------------------------- written by the env
OBSERVATION = (GROUP, "observation")
# The same observation by its named parts (``marl_uav.core.observation.PART_NAMES``): own
# position (..., 2), other UAVs (..., N_UAV - 1, 2), SN positions (..., N_SN, 2) and AoI
# (..., N_SN), views of OBSERVATION, which stays the flat vector the mlp and windows read.
OBSERVATION_PARTS = (GROUP, "obs_parts")
ACTION = (GROUP, "action")
REWARD = (GROUP, "reward")
INFO = (GROUP, "info")
DONE = (GROUP, "done")
TERMINATED = (GROUP, "terminated")
TRUNCATED = (GROUP, "truncated")
# The global state (a centralised critic's input) and the root done flags, (*batch, 1).
STATE = "state"
ROOT_DONE = "done"
ROOT_TERMINATED = "terminated"
ROOT_TRUNCATED = "truncated"
RESET = "_reset"
GROUP_RESET = (GROUP, "_reset")

# ------------------------------------------- written by transforms, collector, replay
# StepCounter: steps taken in the episode before this observation, (*batch, 1).
STEP_COUNT = "step_count"
# CatFrames: the observation window (layout in ``marl_uav.envs.window``).
WINDOW = (GROUP, "obs_window")
# Which window slots hold this episode's frames, (*batch, window) bool: from the step count
# in the env, from the frames it could rebuild in the replay buffer.
WINDOW_MASK = "obs_window_mask"
# RewardSum: each agent's return so far in the episode, (*batch, n_uav, 1).
EPISODE_REWARD = (GROUP, "episode_reward")
# The collector's trajectory ids (the replay buffer finds episode starts with them).
TRAJ_IDS = ("collector", "traj_ids")
# n-step returns: steps to the bootstrapped observation, read by TorchRL's TD(0) as
# gamma ** m. In the group, like the reward it discounts.
STEPS_TO_NEXT = (GROUP, "steps_to_next_obs")

# ---------------------------------------------------- written by networks and losses
EMBEDDING = (GROUP, "embedding")
LOC = (GROUP, "loc")
SCALE = (GROUP, "scale")
# TD3's pre-tanh action
PARAM = (GROUP, "param")
LOG_PROB = (GROUP, "action_log_prob")
STATE_ACTION_VALUE = (GROUP, "state_action_value")
STATE_VALUE = (GROUP, "state_value")
ADVANTAGE = (GROUP, "advantage")
VALUE_TARGET = (GROUP, "value_target")
# With value normalisation (MAPPO's ValueNorm): the value network's own output and the
# target in its units; STATE_VALUE and VALUE_TARGET stay in the reward's units.
NORMALISED_VALUE = (GROUP, "state_value_normalised")
NORMALISED_VALUE_TARGET = (GROUP, "value_target_normalised")
