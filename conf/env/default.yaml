defaults:
  - base_env
  - _self_

# environments stepped together (the batch of the native env)
num_envs: 16
# native: the batched torch simulator; pettingzoo: the ParallelEnv under PettingZooWrapper
backend: native
