#!/usr/bin/env bash
# The field-independence runs (docs/generalisation.md) as they are run on the 2-core
# development machine, after the standard comparison: SAC-TLA across layouts, flat and with
# the set encoder, 3 seeds at 200,000 frames, resumable, from a fixed commit in its own
# work tree (later commits do not change the code a started sweep uses).
#   nohup bash docs/results/layouts/run_layouts.sh > /work/sweeps/run_layouts.log 2>&1 &
#   bash docs/results/layouts/run_layouts.sh snapshot   # run folders + last checkpoints
# On a fresh machine the snapshot's run folders are copied back into $SWEEPS first.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/../../.." && pwd)"
COMMIT="${COMMIT:-adda3a2}"
SWEEPS="${SWEEPS:-/work/sweeps}"
TREE="${TREE:-/work/sweep_layouts}"
SNAPSHOT="$REPO/docs/results/layouts/runs"
PY="${PY:-$REPO/.venv/bin/python}"

if [[ "${1:-}" == "snapshot" ]]; then
  [[ -d "$SWEEPS/layouts" ]] || exit 0
  for run in "$SWEEPS/layouts"/*/; do
    dest="$SNAPSHOT/$(basename "$run")"
    rm -rf "$dest" && mkdir -p "$dest"
    tar -C "$run" --exclude=./logs --exclude=./checkpoints -cf - . | tar -C "$dest" -xf -
    if [[ -f "$run/checkpoints/last.pt" ]]; then
      mkdir -p "$dest/checkpoints" && cp "$run/checkpoints/last.pt" "$dest/checkpoints/"
    fi
  done
  cp "$SWEEPS/layouts/multirun.yaml" "$SNAPSHOT/" 2>/dev/null || true
  exit 0
fi

[[ -d "$TREE" ]] || git -C "$REPO" worktree add --detach "$TREE" "$COMMIT"
[[ "$(git -C "$TREE" rev-parse HEAD)" == "$(git -C "$REPO" rev-parse "$COMMIT")" ]] \
  || { echo "$TREE is not at $COMMIT"; exit 1; }
[[ -x "$PY" ]] || make -C "$REPO" install
if [[ ! -d "$SWEEPS/layouts" && -d "$SNAPSHOT" ]]; then
  mkdir -p "$SWEEPS" && cp -r "$SNAPSHOT" "$SWEEPS/layouts"
fi
cd "$TREE"
export PYTHONPATH="$TREE" OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore
"$PY" -m marl_uav.train -m experiment=layouts budget=standard \
  hydra.sweep.dir="$SWEEPS/layouts" resume=true
