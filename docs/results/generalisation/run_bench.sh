#!/usr/bin/env bash
# Every finished checkpoint of the generalisation measurement through the bench, each
# once (an existing JSON is kept): the fixed-layout SAC-TLA (paper_figs sac_tla seeds), and
# SAC-TLA trained across layouts, flat and with the set encoder (experiment=layouts); the
# set encoder also zero-shot at 30 and 100 SNs. Only the checkpoint is scored: the
# heuristics' and the planner's rows are heuristics_paper*.json, and the planner's at 30 and
# 100 SNs mppi_paper_nsn*.json (made here if missing), all from the same starts.
# Then the figures and the tables are redrawn. Run it after the layouts sweep (run_queue.sh
# does); the run folders come from $SWEEPS, else from the committed snapshots.
#   bash docs/results/generalisation/run_bench.sh
set -euo pipefail
REPO="$(cd "$(dirname "$0")/../../.." && pwd)"
OUT="$REPO/docs/results/generalisation"
SWEEPS="${SWEEPS:-/work/sweeps}"
PY="${PY:-$REPO/.venv/bin/python}"
export PYTHONPATH="$REPO" PYTHONWARNINGS=ignore
cd "$REPO"

run_dir() {  # SWEEP RUN: the live run folder if finished, else the snapshot's
  for base in "$SWEEPS/$1" "$REPO/docs/results/$2"; do
    if [[ -f "$base/$3/evaluation.json" && -f "$base/$3/checkpoints/last.pt" ]]; then
      echo "$base/$3"; return
    fi
  done
}

bench_json() {  # NAME [bench args...]: one JSON + its printed table, unless it exists
  local name="$1"; shift
  [[ -f "$OUT/$name.json" ]] && return 0
  echo "== $name: $*"
  "$PY" -m marl_uav.bench.generalisation --episodes 8 --threads "${THREADS:-2}" --no-progress \
    --json "$OUT/$name.json" "$@" | tee "$OUT/$name.txt"
}

bench() {  # NAME RUN_DIR [bench args...]: the checkpoint alone (a missing run: nothing)
  local name="$1" dir="$2"; shift 2
  [[ -n "$dir" ]] || return 0
  bench_json "$name" --checkpoint "$dir" --methods checkpoint "$@"
}

for seed in 0 1 2; do
  bench "sac_tla_fixed_seed$seed" "$(run_dir paper_figs standard/runs/paper_figs "sac_tla_seed$seed")"
  bench "flat_resample_seed$seed" "$(run_dir layouts layouts/runs "flat_seed$seed")"
  set_dir="$(run_dir layouts layouts/runs "set_seed$seed")"
  bench "set_resample_seed$seed" "$set_dir"
  for n_sn in 30 100; do
    bench "set_resample_seed${seed}_nsn$n_sn" "$set_dir" --override "scenario.n_sn=$n_sn"
  done
done

# The planner's reference at the other sizes (greedy's and static's are
# heuristics_paper_nsn*.json); about 1-1.5 h each on the loaded machine.
for n_sn in 30 100; do
  bench_json "mppi_paper_nsn$n_sn" --scenario paper --override "scenario.n_sn=$n_sn" --methods mppi
done

entries() {  # LABEL PREFIX: one LABEL=FILE entry per seed's JSON that exists
  for seed in 0 1 2; do
    [[ -f "$OUT/$2_seed$seed$3.json" ]] && echo "$1=$OUT/$2_seed$seed$3.json"
  done
  return 0
}
mapfile -t layouts < <(
  entries "SAC-TLA, one layout" sac_tla_fixed ""
  entries "SAC-TLA flat, across layouts" flat_resample ""
  entries "SAC-TLA set, across layouts" set_resample ""
  for method in greedy static; do echo "$method=$OUT/heuristics_paper.json:$method"; done
  echo "mppi (privileged)=$OUT/heuristics_paper.json:mppi"
)
"$PY" -m marl_uav.bench.generalisation_plot "$OUT/layouts.png" "${layouts[@]}" \
  | tee "$OUT/layouts_table.txt"
for n_sn in 30 100; do
  mapfile -t sizes < <(entries "SAC-TLA set, zero-shot" set_resample "_nsn$n_sn")
  [[ ${#sizes[@]} -gt 0 ]] || continue  # no set-encoder checkpoint yet
  for method in greedy static; do sizes+=("$method=$OUT/heuristics_paper_nsn$n_sn.json:$method"); done
  sizes+=("mppi (privileged)=$OUT/mppi_paper_nsn$n_sn.json:mppi")
  "$PY" -m marl_uav.bench.generalisation_plot "$OUT/sizes_nsn$n_sn.png" "${sizes[@]}" \
    | tee "$OUT/sizes_nsn${n_sn}_table.txt"
done
