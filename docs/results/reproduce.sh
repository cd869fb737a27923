#!/usr/bin/env bash
# Every long run behind docs/results, resumable, from the commit each sweep started at, and
# the step that turns their run folders into the committed results (data, no checkpoints).
#   bash docs/results/reproduce.sh                # all sweeps in order, then bench + snapshot
#   bash docs/results/reproduce.sh SWEEP          # one: paper_figs, ppo, ablations, layouts
#   bash docs/results/reproduce.sh bench          # generalisation bench on finished runs
#   bash docs/results/reproduce.sh snapshot       # run folders + policy exports into docs/results
#   bash docs/results/reproduce.sh figures        # redraw every figure and table from the data
# Run it again after a stop: finished jobs are skipped, unfinished ones resume from their
# last checkpoint (which stays in $SWEEPS, never in git). Environment:
#   SWEEPS  where the sweeps run (default: multirun/results in the repository)
#   PY      the Python with marl_uav installed (default: the repository's .venv)
#   SEEDS   the ablations' seeds (default 0,1,2)
# Each sweep runs in a git work tree of its pinned commit under $SWEEPS/trees, so later
# commits do not change the code a started sweep uses.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/../.." && pwd)"
RESULTS="$REPO/docs/results"
SWEEPS="${SWEEPS:-$REPO/multirun/results}"
PY="${PY:-$REPO/.venv/bin/python}"
export OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore

# sweep -> "commit|train overrides|where its run folders are committed"
declare -A SWEEP=(
  [paper_figs]="70aa9e47cea6c3d904d1a7c8e7f1fc09ce8f80f5|experiment=paper_figs budget=standard algorithm=greedy,static,random,sac_tla,sac_critic_ln,sac,tqc,td3 seed=0,1,2|standard/runs/paper_figs"
  [ppo]="86c3a96|experiment=paper_figs budget=standard algorithm=ppo|ppo/runs"
  [ablations]="70aa9e47cea6c3d904d1a7c8e7f1fc09ce8f80f5|experiment=ablations budget=standard seed=${SEEDS:-0,1,2}|standard/runs/ablations"
  [layouts]="adda3a2|experiment=layouts budget=standard trainer.checkpoint_every_frames=5000|layouts/runs"
)
ORDER=(paper_figs ppo ablations layouts)
# policy exports: name -> SWEEP/RUN they are made from
declare -A EXPORTS=(
  [sac_tla_paper]=paper_figs/sac_tla_seed0
  [sac_tla_paper_seed2]=paper_figs/sac_tla_seed2
  [sac_critic_ln_paper]=paper_figs/sac_critic_ln_seed0
  [sac_paper]=paper_figs/sac_seed0
  [ppo_paper]=ppo/ppo_seed0
  [sac_tla_set_layouts]=layouts/set_seed0
)

train_sweep() {  # NAME: start or resume one sweep at its pinned commit
  local name="$1" commit overrides snapshot
  IFS='|' read -r commit overrides snapshot <<< "${SWEEP[$name]}"
  local tree="$SWEEPS/trees/$name"
  [[ -d "$tree" ]] || git -C "$REPO" worktree add --detach "$tree" "$commit"
  [[ "$(git -C "$tree" rev-parse HEAD)" == "$(git -C "$REPO" rev-parse "$commit")" ]] \
    || { echo "$tree is not at $commit" >&2; exit 1; }
  [[ -x "$PY" ]] || make -C "$REPO" install
  # shellcheck disable=SC2086  # the overrides are words
  (cd "$tree" && PYTHONPATH="$tree" "$PY" -m marl_uav.train -m $overrides \
    hydra.sweep.dir="$SWEEPS/$name" resume=true)
}

bench() {  # the generalisation bench on every finished run, each JSON once
  local out="$RESULTS/generalisation"
  run() {  # NAME RUN_DIR [bench args]: one JSON and its printed table, unless it exists
    local name="$1" dir="$2"; shift 2
    [[ -f "$out/$name.json" || ! -f "$dir/checkpoints/last.pt" ]] && return 0
    "$PY" -m marl_uav.bench.generalisation --episodes 8 --threads "${THREADS:-2}" \
      --no-progress --json "$out/$name.json" --checkpoint "$dir" --methods checkpoint "$@" \
      | sed "s|$REPO/||g; s|$SWEEPS|\$SWEEPS|g" > "$out/$name.txt"
  }
  for seed in 0 1 2; do
    run "sac_tla_fixed_seed$seed" "$SWEEPS/paper_figs/sac_tla_seed$seed"
    run "flat_resample_seed$seed" "$SWEEPS/layouts/flat_seed$seed"
    run "set_resample_seed$seed" "$SWEEPS/layouts/set_seed$seed"
    for n_sn in 30 100; do
      run "set_resample_seed${seed}_nsn$n_sn" "$SWEEPS/layouts/set_seed$seed" \
        --override "scenario.n_sn=$n_sn"
    done
  done
  for n_sn in 30 100; do  # the planner's reference at the other sizes (1-1.5 h each)
    [[ -f "$out/mppi_paper_nsn$n_sn.json" ]] && continue
    "$PY" -m marl_uav.bench.generalisation --episodes 8 --no-progress --scenario paper \
      --override "scenario.n_sn=$n_sn" --methods mppi --json "$out/mppi_paper_nsn$n_sn.json" \
      | sed "s|$REPO/||g" > "$out/mppi_paper_nsn$n_sn.txt"
  done
}

snapshot() {  # finished and unfinished run folders, without checkpoints and logs; exports
  for name in "${ORDER[@]}"; do
    local commit overrides snapshot
    IFS='|' read -r commit overrides snapshot <<< "${SWEEP[$name]}"
    [[ -d "$SWEEPS/$name" ]] || continue
    for run in "$SWEEPS/$name"/*/; do
      [[ -f "$run/config.yaml" ]] || continue
      local dest="$RESULTS/$snapshot/$(basename "$run")"
      rm -rf "$dest" && mkdir -p "$dest"
      tar -C "$run" --exclude=./logs --exclude=./checkpoints --exclude=./.train.lock -cf - . \
        | tar -C "$dest" -xf -
    done
    if [[ -f "$SWEEPS/$name/multirun.yaml" ]]; then cp "$SWEEPS/$name/multirun.yaml" "$RESULTS/$snapshot/"; fi
  done
  for export in "${!EXPORTS[@]}"; do
    local sweep="${EXPORTS[$export]%%/*}" run="${EXPORTS[$export]#*/}"
    [[ -f "$SWEEPS/$sweep/$run/checkpoints/last.pt" ]] || continue
    "$PY" -m marl_uav.training.checkpoint export "$SWEEPS/$sweep/$run" \
      "$RESULTS/policies/$export.pt" --run "docs/results/${SWEEP[$sweep]##*|}/$run"
  done
  # Hydra's records and the logs name this machine's folders: keep them relative.
  { grep -rlI --null -e "$SWEEPS" -e "$REPO" "$RESULTS" 2>/dev/null || true; } \
    | xargs -0 -r sed -i "s|$SWEEPS/trees/[A-Za-z_]*|\$WORKTREE|g; s|$SWEEPS|\$SWEEPS|g; s|$REPO/||g"
}

figures() {
  "$PY" -m marl_uav.results.plots results="$RESULTS"
}

case "${1:-all}" in
  all)
    mkdir -p "$SWEEPS"
    for name in "${ORDER[@]}"; do train_sweep "$name"; done
    bench; snapshot; figures ;;
  paper_figs|ppo|ablations|layouts) mkdir -p "$SWEEPS"; train_sweep "$1" ;;
  bench) bench ;;
  snapshot) snapshot ;;
  figures) figures ;;
  *) sed -n '2,15p' "$0" >&2; exit 2 ;;
esac
