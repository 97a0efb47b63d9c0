"""The paper's experiments on our simulator (issue 10, item 3): a resumable runner.

    make experiments [EXPERIMENTS_ARGS="--only sadp,task_only --seeds 0 --budget 2"]
    .venv/bin/python scripts/experiments.py --help

Each unit of work (make a data set, train a variant for a seed, evaluate a variant on a task for
a seed, continuation metrics on the held-out demonstrations) runs the real binaries
(`sadp-tui generate|review|export|eval|metrics`, `sadp-train fit --resume`) and writes its result
as JSON under WORK/results/ (default WORK = target/experiments). A unit whose JSON exists is
skipped, so the runner can be stopped at any point (Ctrl-C, `--budget`) and started again: a
training unit continues from its checkpoint. Finally the runner renders the results as
docs/RESULTS.md (between the markers BEGIN and END of render.py, so prose around them survives)
and the figures as PNGs under docs/figures/; every cell names the runs it comes from, and every
run of the full protocol that has no result yet is listed as missing.

The protocol (DEFAULTS in plan.py, override with `--config FILE.toml`): on the six paper tasks,
success rates over `episodes` episodes for each training seed (on scenes none of the
demonstrations used) for task_only, sadp, no_sg_action, sg_index (predicted switching),
sg_action_only and sadp with oracle switching; continuation metrics and the tau sweep on
`heldout_demos` held-out demonstrations per task (generator seeds from `heldout_seed`, disjoint
from the training demonstrations' 0..29); the lambda_max sensitivity on MeatOffGrill. Work runs
in this order: sadp and task_only (seed 0), oracle switching, the ablations, lambda, then the
other seeds. `[[existing]]` entries let a model that was trained already (the shipped
policies/default) stand for a (variant, seed) so it is not retrained.
"""

# Layout: plan.py (the protocol as units), runner.py (running them resumably), paper.py (the
# paper's numbers), render.py (docs/RESULTS.md and the figures), cli.py (the command line);
# scripts/experiments.py and `python -m experiments` (from scripts/) are its entry points.

from pathlib import Path

# The repository root: relative paths in the protocol, the defaults of the command line and the
# commands shown in RESULTS.md are taken from here.
ROOT = Path(__file__).resolve().parents[2]
