#!/usr/bin/env bash
# Every long run of the development machine, in order, each resumable: the standard
# comparison (paper_figs from 70aa9e4, then ablations), PPO's rows (86c3a96, its tuned
# defaults), then the field-independence runs (adda3a2) and the generalisation bench on
# every finished checkpoint (main's code). Run it again after a stop; finished jobs are
# skipped.
#   nohup bash docs/results/run_queue.sh > /work/sweeps/run_queue.log 2>&1 &
#   bash docs/results/run_queue.sh snapshot   # before a stop: commit what it copies
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
mkdir -p "${SWEEPS:-/work/sweeps}"
bash "$HERE/standard/run_standard.sh" "$@"
bash "$HERE/ppo/run_ppo.sh" "$@"
bash "$HERE/layouts/run_layouts.sh" "$@"
[[ "${1:-}" == "snapshot" ]] || bash "$HERE/generalisation/run_bench.sh"
