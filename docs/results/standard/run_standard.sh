#!/usr/bin/env bash
# The standard-budget comparison as it is being run on the 2-core development machine:
# both sweeps, resumable (run it again to continue), from a fixed commit in its own work
# tree so that later commits do not change the code a started sweep uses.
#   bash docs/results/standard/run_standard.sh            # start or resume, in the foreground
#   nohup bash docs/results/standard/run_standard.sh > /work/sweeps/run_standard.log 2>&1 &
#   bash docs/results/standard/run_standard.sh ablations  # one sweep (paper_figs|ablations)
#   SEEDS=0,1 bash docs/results/standard/run_standard.sh ablations   # some of its seeds
# Snapshot into the repository (every run folder without its logs, with its last
# checkpoint: unfinished runs resume from it elsewhere, finished ones feed the
# generalisation bench):
#   bash docs/results/standard/run_standard.sh snapshot
# On a fresh machine: the snapshot's run folders are copied back into $SWEEPS first.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/../../.." && pwd)"
COMMIT="${COMMIT:-70aa9e47cea6c3d904d1a7c8e7f1fc09ce8f80f5}"
SWEEPS="${SWEEPS:-/work/sweeps}"
TREE="${TREE:-/work/sweep}"
SNAPSHOT="$REPO/docs/results/standard/runs"
PY="${PY:-$REPO/.venv/bin/python}"

if [[ "${1:-}" == "snapshot" ]]; then
  for sweep in paper_figs ablations; do
    [[ -d "$SWEEPS/$sweep" ]] || continue
    for run in "$SWEEPS/$sweep"/*/; do
      name="$(basename "$run")"
      dest="$SNAPSHOT/$sweep/$name"
      rm -rf "$dest" && mkdir -p "$dest"
      tar -C "$run" --exclude=./logs --exclude=./checkpoints -cf - . | tar -C "$dest" -xf -
      if [[ -f "$run/checkpoints/last.pt" ]]; then  # resume, or the generalisation bench
        mkdir -p "$dest/checkpoints" && cp "$run/checkpoints/last.pt" "$dest/checkpoints/"
      else
        rm -rf "$dest/checkpoints"
      fi
    done
    cp "$SWEEPS/$sweep/multirun.yaml" "$SNAPSHOT/$sweep/" 2>/dev/null || true
  done
  exit 0
fi

[[ -d "$TREE" ]] || git -C "$REPO" worktree add --detach "$TREE" "$COMMIT"
[[ "$(git -C "$TREE" rev-parse HEAD)" == "$COMMIT" ]] || { echo "$TREE is not at $COMMIT"; exit 1; }
[[ -x "$PY" ]] || make -C "$REPO" install
for sweep in paper_figs ablations; do  # a fresh machine: the snapshot's runs come back
  if [[ ! -d "$SWEEPS/$sweep" && -d "$SNAPSHOT/$sweep" ]]; then
    mkdir -p "$SWEEPS" && cp -r "$SNAPSHOT/$sweep" "$SWEEPS/$sweep"
  fi
done
# A job killed after its first metrics row but before its first checkpoint: the code at
# $COMMIT refuses its occupied directory on resume (fixed on main in f884621), so its rows
# go aside and it starts again, as main's trainer does.
for run in "$SWEEPS"/{paper_figs,ablations}/*/; do
  [[ -f "$run/metrics.csv" && ! -f "$run/checkpoints/last.pt" && ! -f "$run/evaluation.json" ]] \
    && mv "$run/metrics.csv" "$run/metrics.csv.before_restart"
done
cd "$TREE"
export PYTHONPATH="$TREE" OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore
SEEDS="${SEEDS:-0,1,2}"
if [[ "${1:-paper_figs}" == "paper_figs" ]]; then
  "$PY" -m marl_uav.train -m experiment=paper_figs budget=standard \
    'algorithm=greedy,static,random,sac_tla,sac_critic_ln,sac,tqc,td3' seed="$SEEDS" \
    hydra.sweep.dir="$SWEEPS/paper_figs" resume=true
fi
if [[ -z "${1:-}" || "$1" == "ablations" ]]; then
  "$PY" -m marl_uav.train -m experiment=ablations budget=standard seed="$SEEDS" \
    hydra.sweep.dir="$SWEEPS/ablations" resume=true
fi
