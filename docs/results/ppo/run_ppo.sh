#!/usr/bin/env bash
# PPO's rows of the comparison (experiment=paper_figs budget=standard algorithm=ppo, 3 seeds)
# with its tuned defaults (docs/tuning.md "PPO"), from the commit that set them: the rest of
# paper_figs runs from 70aa9e4, which predates algorithm.reward_scale for PPO.
#   nohup bash docs/results/ppo/run_ppo.sh > /work/sweeps/run_ppo.log 2>&1 &
# (LAUNCHER=basic: one job at a time, beside another sweep)
#   bash docs/results/ppo/run_ppo.sh snapshot
set -euo pipefail
RUN="$(dirname "$0")/../run_pinned.sh"
if [[ "${1:-}" == "snapshot" ]]; then exec bash "$RUN" ppo snapshot; fi
exec bash "$RUN" ppo "${COMMIT:-86c3a96}" \
  experiment=paper_figs budget=standard algorithm=ppo hydra/launcher="${LAUNCHER:-joblib_2}"
