#!/usr/bin/env bash
# The measured improvement loop (issue 32): take over a policy where it fails, train on the
# corrections, measure on unseen scenes; repeat. Each round:
#   1. rollouts of BUNDLE on training-side scenes (eval seed 0: the scenes `generate --seed 0`
#      recorded as the bundle's demonstrations), the scripted operator taking over each rollout
#      that stalls (`eval --take-over scripted`, the stand-in for a person; evaluation scenes are
#      left out) — the corrected episodes are accepted; rollouts the policy finished alone and
#      those that still fail are rejected (only corrections are trained on, as HG-DAgger);
#   2. the bundle's demonstrations regenerated beside them (deterministic: the same seeds give the
#      same episodes) and everything accepted exported (DAgger's aggregation; the trainer weights
#      the operator's frames, corrections.py);
#   3. a warm start from BUNDLE (`sadp-train fit --init`) for EPOCHS epochs;
#   4. the new bundle evaluated on unseen scenes (eval seeds 7,8: 40 episodes) — never corrected.
# A line per round goes to WORK/curve.tsv (round, corrected episodes so far, retraining minutes so
# far, success on unseen scenes) and WORK/curve.png; the last round's bundle is WORK/round<R>/run/bundle.
#
# Usage: scripts/improve.sh TASK BUNDLE WORK [ROUNDS=1]
#   SADP_IMPROVE_ROLLOUTS  rollouts per round on training-side scenes [20]
#   SADP_IMPROVE_AFTER     steps on one subgoal before the operator takes over [40]
#   SADP_IMPROVE_DEMOS     the bundle's demonstrations to regenerate: generate --episodes [40]
#   SADP_IMPROVE_GEN_ARGS  more `generate` arguments the bundle's data used (e.g. --hesitation 0.1)
#   SADP_IMPROVE_EPOCHS    warm-start epochs per round [5]
#   SADP_IMPROVE_FIT_ARGS  more `sadp-train fit` arguments [--procs 2 --points 128]
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 3 ]; then
  echo "usage: scripts/improve.sh TASK BUNDLE WORK [ROUNDS]" >&2
  exit 2
fi
TASK=$1; BUNDLE=$(realpath "$2"); WORK=$3; ROUNDS=${4:-1}
BIN=${SADP_TUI:-target/release/sadp-tui}
[ -x "$BIN" ] || { echo "improve: $BIN is not built (cargo build --release -p sadp-tui)" >&2; exit 1; }
"$BIN" eval --help | grep -q -- --take-over || { echo "improve: $BIN predates eval --take-over (cargo build --release -p sadp-tui)" >&2; exit 1; }
[ -f "$BUNDLE/policy.json" ] || { echo "improve: $BUNDLE is not a policy bundle (no policy.json)" >&2; exit 1; }
ROLLOUTS=${SADP_IMPROVE_ROLLOUTS:-20}
AFTER=${SADP_IMPROVE_AFTER:-40}
DEMOS=${SADP_IMPROVE_DEMOS:-40}
EPOCHS=${SADP_IMPROVE_EPOCHS:-5}
FIT_ARGS=${SADP_IMPROVE_FIT_ARGS:---procs 2 --points 128}
mkdir -p "$WORK"
curve=$WORK/curve.tsv
[ -f "$curve" ] || printf 'round\tcorrected_episodes\tretrain_minutes\tsuccesses\tepisodes\tbundle\n' > "$curve"
success() { python3 -c "import json,sys; t=json.load(open(sys.argv[1]))['tasks'][0]; print(sum(s['successes'] for s in t['seeds']), sum(s['episodes'] for s in t['seeds']))" "$1"; }
if [ ! -f "$WORK/round0.json" ]; then
  "$BIN" --store "$WORK/eval-store" eval --task "$TASK" --policy "$BUNDLE" --episodes 20 --seeds 7,8 --json "$WORK/round0.json" >/dev/null
  read -r ok n < <(success "$WORK/round0.json")
  printf '0\t0\t0\t%s\t%s\t%s\n' "$ok" "$n" "$BUNDLE" >> "$curve"
fi
corrected=0; minutes=0
for r in $(seq 1 "$ROUNDS"); do
  dir=$WORK/round$r; store=$dir/store
  if [ ! -f "$dir/dataset/manifest.json" ]; then
    rm -rf "$store" "$dir/dataset"
    "$BIN" --store "$store" eval --task "$TASK" --policy "$BUNDLE" --episodes "$ROLLOUTS" --seeds 0 \
      --record --take-over scripted --take-over-after "$AFTER" --json "$dir/corrections.json" >/dev/null
    # shellcheck disable=SC2086
    "$BIN" --store "$store" generate --task "$TASK" --episodes "$DEMOS" --seed 0 --quiet ${SADP_IMPROVE_GEN_ARGS:-}
    "$BIN" --store "$store" review --accept-unreviewed --queue --author improve
    "$BIN" --store "$store" export --out "$dir/dataset" --encoder models/text-encoder
  fi
  n_corr=$(python3 -c "import json,sys; print(sum(1 for e in json.load(open(sys.argv[1]))['episodes'] if e.get('frames_by_source',{}).get('policy') and e.get('frames_by_source',{}).get('teleop')))" "$dir/dataset/manifest.json")
  resume=(); [ -f "$dir/run/checkpoint.pt" ] && resume=(--resume)
  start=$(date +%s)
  # shellcheck disable=SC2086
  .venv/bin/sadp-train fit "$dir/dataset" --out "$dir/run" --variant sadp --seed 0 --epochs "$EPOCHS" \
    --init "$BUNDLE" --progress log "${resume[@]}" $FIT_ARGS > "$dir/train.log"
  BUNDLE=$(realpath "$dir/run/bundle")
  corrected=$((corrected + n_corr))
  minutes=$(python3 -c "import sys; print(round(float(sys.argv[1]) + ($(date +%s) - $start) / 60, 1))" "$minutes")
  "$BIN" --store "$WORK/eval-store" eval --task "$TASK" --policy "$BUNDLE" --episodes 20 --seeds 7,8 --json "$dir/eval.json" >/dev/null
  read -r ok n < <(success "$dir/eval.json")
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$r" "$corrected" "$minutes" "$ok" "$n" "$BUNDLE" >> "$curve"
  echo "improve $TASK round $r: $n_corr corrected episodes, $ok / $n on unseen scenes ($minutes min of retraining so far)"
done
# The curve as a figure: success on unseen scenes against corrected episodes and retraining minutes.
.venv/bin/python - "$curve" "$WORK/curve.png" "$TASK" <<'PY'
import csv, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
rate = [100 * int(r["successes"]) / max(1, int(r["episodes"])) for r in rows]
fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharey=True)
for ax, key, label in ((axes[0], "corrected_episodes", "corrected episodes"), (axes[1], "retrain_minutes", "warm-start retraining (min)")):
    ax.plot([float(r[key]) for r in rows], rate, "o-")
    ax.set_xlabel(label)
    ax.grid(alpha=0.3)
axes[0].set_ylabel("success on 40 unseen scenes (%)")
axes[0].set_ylim(0, 100)
fig.suptitle(f"{sys.argv[3]}: corrections by the scripted operator")
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=110)
PY
echo "improve: $curve, $WORK/curve.png"
