#!/usr/bin/env bash
# PPO tuning stage 3: around gamma 0.95, lr 3e-4, reward_scale 0.1, ppo_epochs 20 (stage 2's
# leader: more passes per batch learned much faster), seed 0 unless named
set -euo pipefail
# From the repository (at the commit of docs/tuning.md); SWEEPS: where the runs go; PY: the
# Python with marl_uav installed.
cd "$(dirname "$0")/../../.."
SWEEPS="${SWEEPS:-multirun/results}"
PY="${PY:-.venv/bin/python}"
export OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore
BASE="experiment=ppo_tuning budget=standard algorithm.gamma=0.95 algorithm.lr=3e-4 algorithm.reward_scale=0.1 hydra.sweep.dir=$SWEEPS/ppo_tuning/stage3 resume=true"
$PY -m marl_uav.train -m $BASE seed=1 algorithm.ppo_epochs=20
$PY -m marl_uav.train -m $BASE seed=0 algorithm.ppo_epochs=40
$PY -m marl_uav.train -m $BASE seed=0 algorithm.ppo_epochs=20 algorithm.minibatch_size=200
$PY -m marl_uav.train -m $BASE seed=0 algorithm.ppo_epochs=20 algorithm.entropy_coef=0.0
