#!/usr/bin/env bash
# The multi-task policy bundle (policies/default; shipped until 2026-12-20, now made on demand):
#   30 scripted demonstrations per simulator scene (all nine), accepted and queued, exported with
#   the MiniLM text encoder, and the `sadp` variant trained on them.
# Usage: scripts/default-policy.sh [EPOCHS] [MAX_STEPS]
#   EPOCHS defaults to 28 at lr 3e-4 (SADP_DEFAULT_LR): what fits about 1.6 hours on 2 CPU cores;
#   the paper-scale configuration (2000 epochs at 1e-4) is far out of reach there. After the joint
#   run, `sadp-train fit-head` fits the continuation head alone on frozen features (the jointly
#   trained head is still flat after 28 epochs; see docs/RESULTS.md).
#   MAX_STEPS, when given, stops training early (how the currently shipped bundle was made;
#   policies/default/policy.json records the exact steps and epochs).
set -euo pipefail
cd "$(dirname "$0")/.."
EPOCHS=${1:-28}
MAX_STEPS=${2:-}
WORK=${SADP_DEFAULT_POLICY_WORK:-target/default-policy}
DOWN_DIMS=${SADP_DEFAULT_DOWN_DIMS:-"32 64 128"}
LR=${SADP_DEFAULT_LR:-3e-4}
BIN=target/release/sadp-tui
cargo build --release -p sadp-tui
rm -rf "$WORK" && mkdir -p "$WORK"
for task in put_rubbish_in_bin slide_block_to_target meat_off_grill open_drawer close_drawer \
            put_item_in_drawer sponge_in_plate toy_in_box_close toy_in_drawer_close; do
  "$BIN" --store "$WORK/store" generate --task "$task" --episodes 30 --seed 0 --quiet
done
"$BIN" --store "$WORK/store" review --accept-unreviewed --queue --author default-policy
"$BIN" --store "$WORK/store" export --out "$WORK/dataset" --encoder models/text-encoder
extra=()
[ -n "$MAX_STEPS" ] && extra+=(--max-steps "$MAX_STEPS")
# shellcheck disable=SC2086
.venv/bin/sadp-train fit "$WORK/dataset" --variant sadp --epochs "$EPOCHS" --seed 0 \
  --down-dims $DOWN_DIMS --lr "$LR" --bf16 --out "$WORK/run" --progress log --no-export "${extra[@]}"
# Head-only second stage, then the bundle from its checkpoint (EMA weights).
.venv/bin/sadp-train fit-head "$WORK/run/checkpoint.pt" --out "$WORK/run/checkpoint_head.pt"
rm -rf "$WORK/run/bundle_head"
.venv/bin/sadp-train export "$WORK/run/checkpoint_head.pt" --out "$WORK/run/bundle_head"
rm -rf policies/default && mkdir -p policies
cp -r "$WORK/run/bundle_head" policies/default
cp "$WORK/run/loss_curves.png" "$WORK/run/loss_curves.csv" policies/default/ 2>/dev/null || true
du -sh policies/default
