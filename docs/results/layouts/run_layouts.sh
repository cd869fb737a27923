#!/usr/bin/env bash
# The field-independence runs (docs/generalisation.md): SAC-TLA across layouts, flat and
# with the set encoder, 3 seeds at 200,000 frames, from commit adda3a2.
# A checkpoint every 5,000 frames (not the default 20,000): a set-encoder run takes about
# 4-7 h here beside another job (docs/generalisation.md), and each stop of a session
# loses what came after the last checkpoint. Checkpointing does not change training. It
# holds for jobs that start with it: a resumed run keeps its saved config (set seeds 0-1
# checkpoint every 20,000).
#   nohup bash docs/results/layouts/run_layouts.sh > /work/sweeps/run_layouts.log 2>&1 &
#   bash docs/results/layouts/run_layouts.sh snapshot
set -euo pipefail
RUN="$(dirname "$0")/../run_pinned.sh"
if [[ "${1:-}" == "snapshot" ]]; then exec bash "$RUN" layouts snapshot; fi
exec bash "$RUN" layouts "${COMMIT:-adda3a2}" experiment=layouts budget=standard \
  trainer.checkpoint_every_frames=5000
