# SAC-TLA fine-tuned from a distilled actor (marl_uav.algorithms.finetune): the actor starts
# from algorithm.init_actor (an algorithm=dagger model=tla student), the planner's transitions
# fill half of each batch (RLPD) and the critic warms up on them first. docs/distillation.md
defaults:
  - sac_tla_finetune_schema
  - /model@_global_.model: tla
  - _self_

# registered name (marl_uav.algorithms)
name: sac_tla_finetune
# discount factor
gamma: 0.95
# Adam learning rate of every network and of the entropy coefficient
lr: 3.0e-4
# torch.compile the whole gradient step (null: auto, on for runs of 10,000+ updates)
compile: null
# gradient clipping (null: none)
max_grad_norm: 10.0
# env frames per gradient step (each frame holds every UAV)
batch_size: 64
# env frames in the replay buffer
buffer_size: 200000
# gradient steps per collected env frame
utd_ratio: 0.25
# Polyak factor of the target networks
tau: 0.005
# rewards are multiplied by this in the loss (value scale); metrics keep the env's
reward_scale: 0.1
# steps of each bootstrapped return (1: one-step TD; n-step returns are rebuilt at sampling)
n_steps: 3
# learn from the mean of the UAVs' rewards (cooperative) instead of each UAV's own
team_reward: false
# initial entropy coefficient (tuned automatically)
alpha_init: 0.01
# target entropy per agent; null: -action_dim
target_entropy: null
# critics in the ensemble (twin Q)
num_qvalue_nets: 2
# the actor to start from: a run directory (e.g. algorithm=dagger's), a checkpoint, a policy
# export or an export's name; null: a fresh actor (SAC with demonstrations from scratch)
init_actor: null
# directory of the planner's demonstration shards (null: <run directory>/demos); collected
# where missing, reused where present (not in git)
demos: null
# planner frames of demonstrations (env steps, all UAVs together; whole episodes)
demo_frames: 16000
# environments the planner's demonstration episodes run in side by side
demo_envs: 16
# share of each gradient batch drawn from the demonstrations (RLPD's symmetric sampling)
demo_ratio: 0.5
# critic-only gradient steps on demonstrations (actor frozen) before the actor is released
critic_warmup_updates: 1000
# the teacher: candidates K, horizon H, iterations (algorithm=dagger's cheap 64x30x1)
teacher_samples: 64
teacher_horizon: 30
teacher_iterations: 1
# seed of the teacher's noise and of the demonstration episodes
teacher_seed: 0
# intra-op threads while planning (null: torch's setting)
teacher_num_threads: 1
# the student (init_actor) as the demonstrations' planner's proposal (one more candidate)
teacher_proposal: false
# weight of the behaviour-cloning term (NLL of the planner's actions on the demonstration
# rows, added to the actor's loss; TD3+BC / AWAC style); 0: off, SAC's actor loss alone
bc_coef: 0.0
# constant (bc_coef throughout) or linear (from bc_coef to 0 over bc_frames online frames)
bc_schedule: linear
# online frames over which the linear schedule fades the term to 0
bc_frames: 50000
