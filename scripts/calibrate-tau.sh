#!/usr/bin/env bash
# Closed-loop calibration of a bundle's switching threshold tau (issue 29). The continuation head's
# p_t at subgoal boundaries is not calibrated (a focal-loss head fit on frozen features: p_t often
# sits at 0.2-0.5 where a demonstration's segment ends), so a fixed tau misses boundaries and the
# policy repeats a finished subgoal until the step limit. The held-out gate's best-F1 tau (a few
# demonstrations, open loop) has switched too early before (docs/PAPER.md); this sweep is closed
# loop instead: `eval --tau T` for each candidate on VALIDATION scenes (eval seeds 4,5 by default:
# scenes 400000-400019 and 500000-500019, on which no bundle trains and no result is reported;
# the results use seeds 7,8), and the bundle keeps the tau with the most successes, ties going to
# the lowest candidate (the one nearest the paper's 0.2). The choice is written into the bundle's
# policy.json: `tau`, `provenance.tau_choice` (one line) and `provenance.tau_calibration` (every
# candidate's successes, the seeds, the robot, the rule).
#
# Usage: scripts/calibrate-tau.sh TASK BUNDLE
#   SADP_CALIBRATE_TAUS   candidates [0.2,0.3,0.4,0.5,0.6]
#   SADP_CALIBRATE_SEEDS  eval seeds of the validation scenes [4,5]
#   SADP_CALIBRATE_EPISODES  episodes per seed [20]
#   SADP_CALIBRATE_WRITE  0: print the sweep and the choice, leave the bundle as it is [1]
#   SADP_CALIBRATE_ROBOT  the robot the sweep runs on: sim, or ur5e (the SADP_UR_* environment,
#                         e.g. sadp-ursim --powered --scene TASK; ~12 min per candidate) [sim]
#   SADP_TUI              the sadp-tui binary [target/release/sadp-tui]
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -ne 2 ]; then
  echo "usage: scripts/calibrate-tau.sh TASK BUNDLE" >&2
  exit 2
fi
TASK=$1; BUNDLE=$(realpath "$2")
BIN=${SADP_TUI:-target/release/sadp-tui}
TAUS=${SADP_CALIBRATE_TAUS:-0.2,0.3,0.4,0.5,0.6}
SEEDS=${SADP_CALIBRATE_SEEDS:-4,5}
EPISODES=${SADP_CALIBRATE_EPISODES:-20}
ROBOT=${SADP_CALIBRATE_ROBOT:-sim}
[ -x "$BIN" ] || { echo "calibrate-tau: $BIN is not built (cargo build --release -p sadp-tui)" >&2; exit 1; }
"$BIN" eval --help | grep -q -- '--tau <TAU>' || { echo "calibrate-tau: $BIN predates eval --tau (cargo build --release -p sadp-tui)" >&2; exit 1; }
[ -f "$BUNDLE/policy.json" ] || { echo "calibrate-tau: $BUNDLE is not a policy bundle (no policy.json)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
IFS=, read -r -a taus <<< "$TAUS"
for tau in "${taus[@]}"; do
  "$BIN" --store "$work/store" --robot "$ROBOT" eval --task "$TASK" --policy "$BUNDLE" --tau "$tau" --seeds "$SEEDS" \
    --episodes "$EPISODES" --out "$work/report" --json "$work/tau-$tau.json" > "$work/tau-$tau.log" 2>&1 \
    || { echo "calibrate-tau: eval --tau $tau failed: $(grep -m1 -E '^(error|sadp-tui):' "$work/tau-$tau.log" || tail -1 "$work/tau-$tau.log")" >&2; exit 1; }
done
python3 - "$BUNDLE/policy.json" "$TASK" "$SEEDS" "$EPISODES" "${SADP_CALIBRATE_WRITE:-1}" "$work" "${taus[@]}" <<'PY'
import datetime, json, sys
from pathlib import Path
policy, task, seeds, episodes, write, work, *taus = sys.argv[1:]
rows = []
for tau in taus:
    run = json.loads((Path(work) / f"tau-{tau}.json").read_text())
    t = run["tasks"][0]
    ok = sum(s["successes"] for s in t["seeds"]); n = sum(s["episodes"] for s in t["seeds"])
    rows.append({"tau": float(tau), "successes": ok, "episodes": n, "robot": run["robot"]})
    print(f"{task} tau {float(tau):.2f}: {ok} / {n} ({100 * ok / n:.1f} %) on eval seeds {seeds}")
best = max(rows, key=lambda r: (r["successes"], -r["tau"]))
meta = json.loads(Path(policy).read_text())
old = meta.get("tau")
line = (f"{best['tau']}: closed-loop calibration (scripts/calibrate-tau.sh) on validation scenes, eval seeds {seeds}, "
        f"{episodes} episodes per seed on {best['robot']}: {best['successes']} / {best['episodes']} "
        f"(tau {old}: the bundle's before, " + ", ".join(f"{r['tau']}: {r['successes']}" for r in rows) + ")")
print(f"chosen: tau {best['tau']:.2f} ({line})")
if write != "0":
    meta["tau"] = best["tau"]
    prov = meta.setdefault("provenance", {})
    prov["tau_choice"] = line
    prov["tau_calibration"] = {"rule": "most successes on the validation scenes; ties to the lowest tau",
                               "seeds": [int(s) for s in seeds.split(",")], "episodes_per_seed": int(episodes),
                               "tau_before": old, "candidates": rows, "chosen": best["tau"],
                               "date": datetime.date.today().isoformat()}
    Path(policy).write_text(json.dumps(meta, indent=1))
    print(f"written: {policy}")
PY
