# DAgger on the MPPI planner's labels (marl_uav.algorithms.dagger): the project's actor is
# trained on the planner's actions at the states it visits. Each collected batch is one round
# (trainer.frames_per_batch states); the first, with beta=1, is the planner's own rollouts
# (behaviour cloning). Labels go to algorithm.label_dir (default <run dir>/labels, not in git).
defaults:
  - dagger_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav.algorithms)
name: dagger
# the planner's discount of its planning return (1: the plain sum, as algorithm=mppi)
gamma: 1.0
# Adam learning rate of the actor
lr: 1.0e-3
# gradient clipping (null: none)
max_grad_norm: 10.0
# torch.compile the gradient step (null: auto)
compile: false
# nll (log-likelihood of the planner's action under the tanh-Gaussian) or mse (+ entropy)
loss: nll
# weight of the entropy bonus of the mse loss
entropy_coef: 1.0e-3
# labels per gradient step
batch_size: 256
# gradient steps after the first round (behaviour cloning)
bc_updates: 500
# gradient steps after each later round, on all labels so far
updates_per_round: 200
# probability that the planner acts instead of the student in the first round's slots
beta: 1.0
# beta is multiplied by this after every round
beta_decay: 0.5
# labels the aggregated dataset keeps (a ring on disk; the oldest go first)
dataset_size: 200000
# where the rounds' states and label shards go (null: <run directory>/labels)
label_dir: null
# planner: candidates K per state and iteration (mppi's 256 x 3 labels 12x slower, same AoI)
samples: 64
# planner: slots H each candidate covers
horizon: 30
# planner: refinement rounds per state (algorithm=mppi: 3)
iterations: 1
# planner: MPPI softmax temperature, in units of the candidates' return standard deviation
temperature: 0.5
# planner: standard deviation of the Gaussian action noise
noise_std: 0.3
# planner: mppi or cem
method: mppi
# planner: candidates the cem refit keeps
elites: 16
# planner: the student's closed-loop sequence is a candidate beside greedy's (warm start)
student_proposal: false
# states per planning call and per label shard
chunk: 64
# seed of the planner's noise and of the beta draws
seed: 0
# intra-op threads while planning (null: torch's setting)
num_threads: 1
# the student's start: a trained actor (run dir, checkpoint or export; e.g. a fine-tune's for
# a second DAgger round, with student_proposal=true as its teacher's proposal); null: fresh
init_actor: null
# teacher budget by round: stage i starts at round teacher_rounds[i] (first 0); [] = the
# samples/iterations above every round. e.g. [0, 10] with samples [64, 256], iterations [1, 3]
teacher_rounds: []
# teacher budget by round: candidates K of each stage
teacher_samples: []
# teacher budget by round: iterations of each stage
teacher_iterations: []
# regret weighting in [0, 1] (needs student_proposal=true): a label's loss weighted by the
# planner's predicted gain of its plan over the student's own closed loop, (1 - w) + w
# gain / mean gain (AggreVaTe-style); 0: plain DAgger
regret_weight: 0.0
# each minibatch mirrors a random half of its labels in the diagonal x = y, a symmetry of
# the model (marl_uav.core.symmetry): twice the states at no labelling cost
mirror_labels: false
