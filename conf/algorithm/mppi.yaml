# MPPI over the simulator itself: a PRIVILEGED REFERENCE, not a competitor. It reads the full
# state and plans with the system model, so its AoI is an upper bound for what learners could
# reach. Evaluation only: python -m marl_uav.evaluate algorithm=mppi scenario=paper episodes=8
defaults:
  - mppi_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav.algorithms)
name: mppi
# discount of the planning return sum_h gamma^h sum_j r_j (1: the plain sum)
gamma: 1.0
# candidate joint action sequences K per environment and iteration (candidate 0: greedy's)
samples: 256
# slots H each candidate covers (cut at the episode's end)
horizon: 30
# refinement rounds per slot
iterations: 3
# MPPI softmax temperature, in units of the candidates' return standard deviation
temperature: 0.5
# standard deviation of the Gaussian action noise (actions lie in the unit disc)
noise_std: 0.3
# mppi (softmax-weighted mean) or cem (mean and scale of the best `elites`)
method: mppi
# candidates the cem refit keeps
elites: 16
# seed of the planner's noise generator (the episodes' starts come from the run's seed)
seed: 0
# intra-op threads while planning (null: torch's setting); 1 is fastest on a small shared CPU
num_threads: 1
# a trained run dir or checkpoint (e.g. dagger's): its policy's sequence joins greedy's (null: none)
proposal: null
