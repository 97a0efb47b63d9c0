"""The paper's experiments on our simulator (issue 10, item 3; issue 16, item 7): a resumable runner.

    make experiments [EXPERIMENTS_ARGS="--only sadp,task_only --seeds 0 --budget 2"]
    .venv/bin/sadp-experiments --help

Each unit of work (make a data set, train a variant for a seed, evaluate a variant on a task for
a seed, continuation metrics on the held-out demonstrations) runs the real binaries
(`sadp-tui generate|review|export|eval|metrics`, `sadp-train fit --resume`) and writes its result
as JSON under RESULTS (default docs/results/, committed with the repository so the experiments
resume on another machine; results of older runs under WORK/results/ are still read; data, runs,
logs and reports stay under WORK = target/experiments). A unit whose JSON exists is skipped, so the
runner can be stopped at any point (Ctrl-C, `--budget`) and started again: a training unit
continues from its checkpoint. Finally the runner renders the results as docs/RESULTS.md (between
the markers BEGIN and END of render.py, so prose around them survives) and the figures as PNGs
under docs/figures/; every cell names the runs it comes from, and every run of the full protocol
that has no result yet is listed as missing.

The protocol (DEFAULTS in plan.py, override with `--config FILE.toml`). `protocol = "per_task"`
(the default, the paper's §IV-A): every (variant, seed, task) is its own model —
data-train-<task> (train_demos scripted demonstrations of that task, or the export
<task_datasets_dir>/<task>/dataset), train-<variant>-s<seed>-<task> (`sadp-train fit` with the
trainer's defaults plus `epochs` and `fit_args`; its result records the run's open-loop gate.json
and training wall time), eval-<row>-s<seed>-<task>-e<eval seed>-n<episodes>,
metrics-<variant>-s<seed>-<task>-n<N> on data-heldout-<task>. `protocol = "multi_task"`: one model
per (variant, seed) on the train_tasks set (data-train, train-<variant>-s<seed>,
eval-<row>-s<seed>-e<eval seed>-<task>-n<episodes>, metrics-<variant>-s<seed>-n<N> on
data-heldout). Both: on the six paper tasks, success rates over `episodes` episodes for each
training seed (on scenes none of the demonstrations used) for task_only, sadp, no_sg_action,
sg_index (predicted switching), sg_action_only and sadp with oracle switching; continuation
metrics and the tau sweep on `heldout_demos` held-out demonstrations per task (generator seeds
from `heldout_seed`, disjoint from the training demonstrations'); the lambda_max sensitivity on
MeatOffGrill (per task: on its own model). Work runs in this order: sadp and task_only (seed 0),
oracle switching, the ablations, lambda, then the other seeds. `[[existing]]` entries let a model
that was trained already stand for a (variant, seed[, task]) so it is not retrained: the shipped
policies/<task> bundles for (sadp, 0, task), policies/default for the multi-task (sadp, 0).
"""

# Layout: plan.py (the protocol as units), runner.py (running them resumably), paper.py (the
# paper's numbers), render.py (docs/RESULTS.md and the figures), cli.py (the command line);
# `sadp-experiments` (installed editable by `make setup` from scripts/pyproject.toml) and
# `python -m sadp_experiments` are its entry points.

from pathlib import Path

# The repository root: relative paths in the protocol, the defaults of the command line and the
# commands shown in RESULTS.md are taken from here.
ROOT = Path(__file__).resolve().parents[2]
