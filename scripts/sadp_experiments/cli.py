"""The command line (`sadp-experiments --help`)."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from . import ROOT
from . import __doc__ as _DOC
from .plan import ONLY_NAMES, load_config, plan_units, select
from .render import render
from .runner import Runner


def csv(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def parser(prog: str | None = None) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=_DOC.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="Names for --only: " + ", ".join(ONLY_NAMES) + ". Example: --only sadp,task_only "
                                "--seeds 0 --episodes 20 --budget 3")
    p.add_argument("--config", type=Path,
                   help="TOML file overriding the protocol defaults (see DEFAULTS in scripts/sadp_experiments/plan.py)")
    p.add_argument("--work", default=str(ROOT / "target/experiments"),
                   help="work folder (runs/, data/, logs/, raw/, reports/; results/ of older runs is still read)")
    p.add_argument("--results", default=str(ROOT / "docs/results"),
                   help="folder of the units' result files (committed: the experiments resume from them elsewhere)")
    p.add_argument("--only", type=csv, help="rows / parts to run, comma separated (their models and data come along)")
    p.add_argument("--seeds", type=lambda s: [int(x) for x in csv(s)], help="training seeds in scope, e.g. 0")
    p.add_argument("--tasks", type=csv, help="tasks in scope (default: the config's tasks); per_task: also the models "
                   "trained and their metrics")
    p.add_argument("--episodes", type=int, help="episodes per evaluation run (protocol parameter; default 20)")
    p.add_argument("--budget", type=float, help="hours; stop (resumably) once spent")
    p.add_argument("--bin", default=str(ROOT / "target/release/sadp-tui"), help="the sadp-tui binary")
    p.add_argument("--sadp-train", default=str(ROOT / ".venv/bin/sadp-train"), help="the sadp-train executable")
    p.add_argument("--results-md", type=Path, default=ROOT / "docs/RESULTS.md", help="where to render the results")
    p.add_argument("--figures", type=Path, default=ROOT / "docs/figures", help="folder for the PNG figures")
    p.add_argument("--dry-run", action="store_true", help="list the units in scope and whether each is done")
    p.add_argument("--render-only", action="store_true", help="only render RESULTS.md and the figures")
    p.add_argument("--no-render", action="store_true", help="do not render RESULTS.md")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    args = parser(prog).parse_args(argv)
    cfg = load_config(args.config)
    if args.episodes is not None:
        cfg["episodes"] = args.episodes
    if args.only:
        bad = [o for o in args.only if o not in ONLY_NAMES]
        if bad:
            raise SystemExit(f"experiments: --only {','.join(bad)}: unknown (known: {', '.join(ONLY_NAMES)})")
    runner = Runner(cfg, args)
    units = plan_units(cfg)
    scope = select(units, args.only, args.seeds, args.tasks)
    rc = 0
    if args.dry_run:
        print(f"protocol {cfg['protocol']}; sadp-train fit arguments of every trained model: "
              f"{shlex.join(runner.fit_args()) or '(none: the trainer defaults)'}")
        for u in scope:
            e = runner.existing_for(u.params["variant"], u.seed, u.params.get("task")) if (
                u.kind == "train" and u.params.get("lambda_max") is None) else None
            note = ""
            if e:
                there = (ROOT / e["bundle"] / "policy.json").is_file()
                note = f" [existing bundle {e['bundle']}, not retrained" + ("" if there else "; not there yet: ship it") + "]"
            print(f"{'done' if runner.done(u.id) else 'todo'}  {u.id}  — {u.describe()}{note}")
        return 0
    if not args.render_only:
        if not runner.bin.is_file():
            raise SystemExit(f"experiments: {runner.bin} not found (cargo build --release -p sadp-tui, or --bin)")
        try:
            rc = runner.execute(scope)
        except KeyboardInterrupt:
            print("\nexperiments: interrupted; run again to continue", flush=True)
            rc = 130
    if not args.no_render:
        render(runner, cfg, args.results_md, args.figures)
        print(f"experiments: rendered {args.results_md} and figures in {args.figures}")
    return rc

