#!/usr/bin/env bash
# One resumable sweep from a pinned commit in its own work tree, so that later commits do
# not change the code a started sweep uses; its state is snapshotted into the repository.
#   bash docs/results/run_pinned.sh NAME COMMIT TRAIN_ARGS...   # start or resume
#   bash docs/results/run_pinned.sh NAME snapshot               # run folders + last checkpoints
# The sweep runs in $SWEEPS/NAME (default /work/sweeps), the tree is /work/sweep_NAME, and
# the snapshot is docs/results/NAME/runs; on a fresh machine it is copied back first.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/../.." && pwd)"
NAME="$1"; shift
SWEEPS="${SWEEPS:-/work/sweeps}"
SNAPSHOT="$REPO/docs/results/$NAME/runs"
PY="${PY:-$REPO/.venv/bin/python}"

if [[ "${1:-}" == "snapshot" ]]; then
  [[ -d "$SWEEPS/$NAME" ]] || exit 0
  for run in "$SWEEPS/$NAME"/*/; do
    dest="$SNAPSHOT/$(basename "$run")"
    rm -rf "$dest" && mkdir -p "$dest"
    tar -C "$run" --exclude=./logs --exclude=./checkpoints -cf - . | tar -C "$dest" -xf -
    if [[ -f "$run/checkpoints/last.pt" ]]; then  # resume, or the generalisation bench
      mkdir -p "$dest/checkpoints" && cp "$run/checkpoints/last.pt" "$dest/checkpoints/"
    fi
  done
  cp "$SWEEPS/$NAME/multirun.yaml" "$SNAPSHOT/" 2>/dev/null || true
  exit 0
fi

COMMIT="$1"; shift
TREE="/work/sweep_$NAME"
[[ -d "$TREE" ]] || git -C "$REPO" worktree add --detach "$TREE" "$COMMIT"
[[ "$(git -C "$TREE" rev-parse HEAD)" == "$(git -C "$REPO" rev-parse "$COMMIT")" ]] \
  || { echo "$TREE is not at $COMMIT"; exit 1; }
[[ -x "$PY" ]] || make -C "$REPO" install
if [[ ! -d "$SWEEPS/$NAME" && -d "$SNAPSHOT" ]]; then
  mkdir -p "$SWEEPS" && cp -r "$SNAPSHOT" "$SWEEPS/$NAME"
fi
cd "$TREE"
export PYTHONPATH="$TREE" OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore
"$PY" -m marl_uav.train -m "$@" hydra.sweep.dir="$SWEEPS/$NAME" resume=true
