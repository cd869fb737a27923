# Large-batch collection for on-policy learners (mappo, ippo): the batched simulator steps
# many environments at once, each for a short rollout of a collected batch.
defaults:
  - base_env
  - _self_

# environments stepped together: the most whose rollouts of at least 32 slots make up
# trainer.frames_per_batch exactly (1,024 at trainer=onpolicy's 32,768; 5 at trainer=tiny's 200)
num_envs: ${marl_uav_rollout_envs:${trainer.frames_per_batch}}
# native: the batched torch simulator; pettingzoo: the ParallelEnv under PettingZooWrapper
backend: native
