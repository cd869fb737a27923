#!/usr/bin/env bash
# PPO tuning stage 2 around the stage-1 leader (gamma 0.95, lr 3e-4, reward_scale 0.1), seed 0
set -euo pipefail
# From the repository (at the commit of docs/tuning.md); SWEEPS: where the runs go; PY: the
# Python with marl_uav installed.
cd "$(dirname "$0")/../../.."
SWEEPS="${SWEEPS:-multirun/results}"
PY="${PY:-.venv/bin/python}"
export OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore
BASE="experiment=ppo_tuning budget=standard seed=0 algorithm.gamma=0.95 algorithm.lr=3e-4 algorithm.reward_scale=0.1 hydra.sweep.dir=$SWEEPS/ppo_tuning/stage2 resume=true"
$PY -m marl_uav.train -m $BASE algorithm.ppo_epochs=5,20
$PY -m marl_uav.train -m $BASE algorithm.minibatch_size=200,1600
$PY -m marl_uav.train -m $BASE algorithm.entropy_coef=0.0,0.001
