#!/usr/bin/env bash
# Every long run of the development machine, in order, each resumable: the standard
# comparison (paper_figs from 70aa9e4), PPO's rows (86c3a96, its tuned defaults), the
# ablations at 2 seeds (70aa9e4), the field-independence runs (adda3a2), the
# generalisation bench on every finished checkpoint (main's code), and the ablations'
# third seed last. Run it again after a stop; finished jobs are skipped. Edit these
# scripts by writing a copy and moving it over (mv): bash reads a running script as it
# goes, so an in-place edit breaks it.
#   nohup bash docs/results/run_queue.sh > /work/sweeps/run_queue.log 2>&1 &
#   bash docs/results/run_queue.sh snapshot   # before a stop: commit what it copies
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
mkdir -p "${SWEEPS:-/work/sweeps}"
if [[ "${1:-}" == "snapshot" ]]; then
  for sweep in standard/run_standard.sh ppo/run_ppo.sh layouts/run_layouts.sh; do
    bash "$HERE/$sweep" snapshot
  done
  exit 0
fi
bash "$HERE/standard/run_standard.sh" paper_figs
bash "$HERE/ppo/run_ppo.sh"
SEEDS=0,1 bash "$HERE/standard/run_standard.sh" ablations  # the issue's minimum first
bash "$HERE/layouts/run_layouts.sh"
bash "$HERE/generalisation/run_bench.sh"
bash "$HERE/standard/run_standard.sh" ablations  # the third seed, where time allows
