#!/usr/bin/env bash
# The shipped per-task policy bundles (policies/<task>/), the paper's recipe: each task trained on
# its own (SADP §IV-A). For each task: scripted demonstrations (generate), accepted and queued,
# exported with the MiniLM text encoder, `sadp-train fit` with the 2-core recipe (its open-loop
# gate on held-out demonstrations reported at every checkpoint), and the bundle copied into
# policies/<task>. Runs are resumable: the work folder (outside the repository) keeps each task's
# store, dataset and run; a run that was stopped continues from its checkpoint.
#
# Usage: scripts/task-policies.sh [--data-only] [TASK ...]      (default: all nine tasks)
#   SADP_TASK_WORK      work folder   [${XDG_DATA_HOME:-~/.local/share}/sadp/task-policies]
#   SADP_TASK_EPISODES  demonstrations per task [40]
#   SADP_TASK_EPOCHS    training epochs per task [100, the trainer's default] (the shipped bundles
#                       are warm starts of earlier ones: docs/RESULTS.md lists each one's history;
#                       each policy.json records its last run's epochs, init and gate)
#   SADP_TASK_PERTURBATION  corrective demonstrations: `generate --perturbation` in metres [0]
#   SADP_TASK_HESITATION    one-step stops of travel: `generate --hesitation` [0.1 for close_drawer and
#                           toy_in_drawer_close (their shipped bundles), 0 otherwise]
#   SADP_TASK_OBSERVE   record the points of these plan objects only: `generate --observe` [every object]
#   SADP_TASK_FIT_ARGS  extra arguments for `sadp-train fit` (`--procs 2` trains with two processes on
#                       two cores). put_item_in_drawer's shipped bundle: `SADP_TASK_EPISODES=120
#                       SADP_TASK_OBSERVE=item,drawer,handle SADP_TASK_EPOCHS=72
#                       SADP_TASK_FIT_ARGS="--procs 2 --points 128"` (the same 120 demonstrations,
#                       from scratch; its run was planned for 96 epochs and resumed with 76 at step
#                       8,000 and with 72 at step 14,000, which ended it: docs/RESULTS.md)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA_ONLY=0
if [ "${1:-}" = "--data-only" ]; then DATA_ONLY=1; shift; fi
TASKS=("$@")
[ ${#TASKS[@]} -eq 0 ] && TASKS=(put_rubbish_in_bin slide_block_to_target meat_off_grill open_drawer \
  close_drawer put_item_in_drawer sponge_in_plate toy_in_box_close toy_in_drawer_close)
WORK=${SADP_TASK_WORK:-${XDG_DATA_HOME:-$HOME/.local/share}/sadp/task-policies}
EPISODES=${SADP_TASK_EPISODES:-40}
EPOCHS=${SADP_TASK_EPOCHS:-100}
PERTURBATION=${SADP_TASK_PERTURBATION:-0}
BIN=${SADP_TUI:-target/release/sadp-tui}
[ -x "$BIN" ] || cargo build --release -p sadp-tui
mkdir -p "$WORK"
for task in "${TASKS[@]}"; do
  dir="$WORK/$task"
  if [ ! -f "$dir/dataset/manifest.json" ]; then
    rm -rf "$dir/store" "$dir/dataset"
    case "$task" in close_drawer | toy_in_drawer_close) hesitation=0.1 ;; *) hesitation=0 ;; esac
    "$BIN" --store "$dir/store" generate --task "$task" --episodes "$EPISODES" --seed 0 --quiet \
      --perturbation "$PERTURBATION" --hesitation "${SADP_TASK_HESITATION:-$hesitation}" \
      ${SADP_TASK_OBSERVE:+--observe "$SADP_TASK_OBSERVE"}
    "$BIN" --store "$dir/store" review --accept-unreviewed --queue --author task-policies
    "$BIN" --store "$dir/store" export --out "$dir/dataset" --encoder models/text-encoder
  fi
  [ "$DATA_ONLY" = 1 ] && continue
  resume=()
  [ -f "$dir/run/checkpoint.pt" ] && resume=(--resume)
  # shellcheck disable=SC2086
  .venv/bin/sadp-train fit "$dir/dataset" --out "$dir/run" --variant sadp --seed 0 \
    --epochs "$EPOCHS" --progress log "${resume[@]}" ${SADP_TASK_FIT_ARGS:-}
  rm -rf "policies/$task" && mkdir -p policies
  cp -r "$dir/run/bundle" "policies/$task"
  cp "$dir/run/loss_curves.png" "$dir/run/gate.json" "policies/$task/" 2>/dev/null || true
  du -sh "policies/$task"
done
