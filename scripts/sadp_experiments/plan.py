"""The experiment protocol: its defaults (overridden by `--config FILE.toml`), the rows and
variants, and the units of work it makes (data, train, eval, metrics) in work order."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

PAPER_TASKS = ["put_rubbish_in_bin", "slide_block_to_target", "meat_off_grill", "open_drawer", "close_drawer",
               "put_item_in_drawer"]
ALL_TASKS = PAPER_TASKS + ["sponge_in_plate", "toy_in_box_close", "toy_in_drawer_close"]

# sadp-train fit arguments of the multi-task protocol (those of scripts/default-policy.sh).
MULTI_TASK_FIT_ARGS = ["--epochs", "40", "--down-dims", "32", "64", "128", "--lr", "3e-4", "--bf16",
                       "--checkpoint-every", "100"]
# Demonstrations per training set when the runner generates one: per task as scripts/task-policies.sh
# (SADP_TASK_EPISODES) makes the shipped policies/<task> bundles; per scene as the shipped default.
TRAIN_DEMOS = {"per_task": 40, "multi_task": 30}
PROTOCOLS = ("per_task", "multi_task")

DEFAULTS: dict = {
    # "per_task" (the paper's §IV-A: each task trained on its own): one model per (variant, seed,
    # task), trained on demonstrations of that task only and evaluated on that task; "multi_task":
    # one model per (variant, seed) on the train_tasks set, evaluated on every task.
    "protocol": "per_task",
    # Tasks evaluated (success, continuation metrics): the paper's six simulated tasks. Per task,
    # also the tasks trained.
    "tasks": PAPER_TASKS,
    # multi_task: tasks of the training set when the runner generates it (the shipped policy's nine scenes).
    "train_tasks": ALL_TASKS,
    # Training seeds. The model of training seed s is evaluated with `sadp-tui eval --seeds
    # s + eval_seed_offset` (episode e runs scene seed that·100000 + e, disjoint from the
    # demonstrations' generator seeds 0…train_demos-1 and heldout_seed…), or with every one of eval_seeds.
    "seeds": [0, 1, 2],
    "eval_seeds": [],
    "eval_seed_offset": 1,
    "episodes": 20,
    "max_steps": 150,
    "tau": 0.2,
    # Demonstrations per task (per_task) or per train task (multi_task) when the runner generates a
    # training set; unset: TRAIN_DEMOS of the protocol (40 per task, 30 per scene).
    "train_demos": None,
    "train_seed": 0,
    "heldout_demos": 30,
    "heldout_seed": 1000,
    # multi_task: an existing export to train on (the shipped policy's); when it is missing the runner
    # generates train_demos per train task, accepts, queues and exports them under WORK.
    "dataset": "target/default-policy/dataset",
    # per_task: a folder of existing per-task exports, <task_datasets_dir>/<task>/dataset (as
    # scripts/task-policies.sh leaves them), used as they are; a task without one there (or "") has
    # its set generated under WORK like the multi-task set.
    "task_datasets_dir": "",
    # sadp-train fit arguments shared by every variant. Unset: per_task passes none (the trainer's own
    # defaults: `sadp-train fit --help`, train/README.md), multi_task MULTI_TASK_FIT_ARGS ...
    "fit_args": None,
    # ... and per_task adds `--epochs N` when set (unset: the trainer's default epochs).
    "epochs": None,
    # multi_task only: when an [[existing]] multi-task sadp bundle is there, every model is trained
    # like it (its epochs, steps, lr, batch size, bf16 and U-Net widths, read from its policy.json), so
    # the variants differ only in the variant.
    "match_existing": True,
    "lambda_values": [0.05, 0.1, 0.2, 0.5, 1.0],
    "lambda_default": 0.1,
    "lambda_task": "meat_off_grill",
    # multi_task only — "main": the multi-task set (lambda_default reuses the sadp model); "task": a set
    # of train_demos demonstrations of lambda_task only. per_task: always lambda_task's own set, and
    # lambda_default is lambda_task's sadp model.
    "lambda_dataset": "task",
    # Models trained already that stand for a (variant, seed) without retraining: an entry with `task`
    # is a per-task bundle (per_task protocol), one without a multi-task bundle (multi_task protocol).
    # `run` says where it was trained; `wall_s` may give its training wall time. An `optional` entry
    # whose bundle is not there is skipped (the unit is trained): policies/default is no longer
    # shipped (`make default-policy` makes it).
    "existing": [
        {"variant": "sadp", "seed": 0, "bundle": "policies/default", "run": "target/dp2/run", "optional": True},
        *({"variant": "sadp", "seed": 0, "task": t, "bundle": f"policies/{t}", "run": "scripts/task-policies.sh"}
          for t in ALL_TASKS),
    ],
}

# Rows of the success tables: name → (variant trained, switching, label).
ROWS = {
    "task_only": ("task_only", "predicted", "task_only (TARAD-like)"),
    "sadp": ("sadp", "predicted", "SADP"),
    "sadp_oracle": ("sadp", "oracle", "SADP (Oracle Transition)"),
    "no_sg_action": ("no_sg_action", "predicted", "SADP (w/o SG-Action)"),
    "sg_index": ("sg_index", "predicted", "SADP (SG-Index)"),
    "sg_action_only": ("sg_action_only", "oracle", "SADP (SG-Action Only)"),
}
HEAD_VARIANTS = ("sadp", "no_sg_action", "sg_index")
# Work order within a seed (issue 10): main comparison, oracle switching, ablations, lambda.
PHASES = [["sadp", "task_only"], ["sadp_oracle"], ["no_sg_action", "sg_index", "sg_action_only"], ["lambda"]]
ONLY_NAMES = list(ROWS) + ["lambda", "metrics"]

TASK_HEAD = {
    "put_rubbish_in_bin": "PutRubbishInBin", "slide_block_to_target": "SlideBlockToTarget",
    "meat_off_grill": "MeatOffGrill", "open_drawer": "OpenDrawer", "close_drawer": "CloseDrawer",
    "put_item_in_drawer": "PutItemInDrawer", "sponge_in_plate": "SpongeInPlate",
    "toy_in_box_close": "ToyInBoxClose", "toy_in_drawer_close": "ToyInDrawerClose",
}


def load_config(path: Path | None) -> dict:
    cfg = copy.deepcopy(DEFAULTS)
    if path is not None:
        with open(path, "rb") as f:
            user = tomllib.load(f)
        unknown = sorted(set(user) - set(DEFAULTS))
        if unknown:
            raise SystemExit(f"experiments: {path}: unknown keys {unknown} (known: {sorted(DEFAULTS)})")
        cfg.update(user)
    if cfg["protocol"] not in PROTOCOLS:
        raise SystemExit(f"experiments: protocol must be one of {', '.join(PROTOCOLS)}, not {cfg['protocol']!r}")
    for t in cfg["tasks"] + cfg["train_tasks"] + [cfg["lambda_task"]]:
        if t not in TASK_HEAD:
            raise SystemExit(f"experiments: unknown task {t!r} (known: {', '.join(TASK_HEAD)})")
    if cfg["lambda_dataset"] not in ("main", "task"):
        raise SystemExit(f"experiments: lambda_dataset must be 'main' or 'task', not {cfg['lambda_dataset']!r}")
    if cfg["train_demos"] is None:
        cfg["train_demos"] = TRAIN_DEMOS[cfg["protocol"]]
    if cfg["fit_args"] is None:
        cfg["fit_args"] = list(MULTI_TASK_FIT_ARGS) if cfg["protocol"] == "multi_task" else []
    if cfg["epochs"] is not None:
        if cfg["protocol"] != "per_task":
            raise SystemExit("experiments: `epochs` is a per_task key (multi_task: put --epochs in fit_args)")
        if "--epochs" in map(str, cfg["fit_args"]):
            raise SystemExit("experiments: give the epochs once: `epochs` or --epochs in fit_args, not both")
    return cfg


def per_task(cfg: dict) -> bool:
    return cfg["protocol"] == "per_task"


def lam_name(lam: float) -> str:
    return f"{lam:g}"


@dataclass
class Unit:
    """One unit of work; `id` names its result file WORK/results/<id>.json."""

    id: str
    kind: str  # data | train | eval | metrics
    tags: set[str]
    seed: int = 0
    deps: list[str] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    phase: int = 0

    def describe(self) -> str:
        p = self.params
        own = p.get("per_task")  # a per-task unit: its model is trained on p["task"] only
        if self.kind == "train":
            lam = f" lambda_max {lam_name(p['lambda_max'])}" if p.get("lambda_max") is not None else ""
            return f"train {p['variant']} seed {self.seed}" + (f" on {p['task']}" if own else "") + lam
        if self.kind == "eval":
            return (f"eval {p['row']} (seed {self.seed}, eval seed {p['eval_seed']}) on {p['task']}, {p['episodes']} episodes"
                    + (f", {p['task']}'s own model" if own else ""))
        if self.kind == "metrics":
            return (f"continuation metrics + tau sweep of {p['variant']} seed {self.seed}"
                    + (f" on {p['task']} ({p['task']}'s own model)" if own else ""))
        return f"data: {p['what']}"


def train_id(variant: str, seed: int, lam: float | None = None, dataset: str = "main", task: str | None = None) -> str:
    """multi_task: train-<variant>-s<seed>[-lam<l>-<dataset>]; per_task: train-<variant>-s<seed>-<task>[-lam<l>]."""
    if task is not None:
        return f"train-{variant}-s{seed}-{task}" + ("" if lam is None else f"-lam{lam_name(lam)}")
    suffix = "" if lam is None else f"-lam{lam_name(lam)}-{dataset}"
    return f"train-{variant}-s{seed}{suffix}"


def eval_id(row: str, seed: int, eval_seed: int, task: str, episodes: int, per_task: bool) -> str:
    """multi_task: eval-<row>-s<seed>-e<es>-<task>-n<N>; per_task (the model of <task>):
    eval-<row>-s<seed>-<task>-e<es>-n<N>, the train unit's tail first."""
    if per_task:
        return f"eval-{row}-s{seed}-{task}-e{eval_seed}-n{episodes}"
    return f"eval-{row}-s{seed}-e{eval_seed}-{task}-n{episodes}"


def plan_units(cfg: dict) -> list[Unit]:
    """Every unit of the full protocol (cfg["protocol"]), in work order."""
    units: dict[str, Unit] = {}
    order: list[str] = []

    def add(u: Unit) -> None:
        if u.id not in units:
            units[u.id] = u
            order.append(u.id)

    if per_task(cfg):
        plan_per_task(cfg, add)
    else:
        plan_multi_task(cfg, add)
    return [units[i] for i in order]


def plan_multi_task(cfg: dict, add) -> None:
    add(Unit("data-train", "data", {"data"}, params={"what": "training set", "name": "train", "set": "train"}))
    add(Unit("data-heldout", "data", {"data", "metrics"},
             params={"what": f"{cfg['heldout_demos']} held-out demonstrations per task (seeds from {cfg['heldout_seed']})",
                     "name": "heldout", "set": "heldout"}))
    for seed in cfg["seeds"]:
        eval_seeds = cfg["eval_seeds"] or [seed + cfg["eval_seed_offset"]]
        for phase, names in enumerate(PHASES):
            for name in names:
                if name == "lambda":
                    lam_units(cfg, seed, phase, eval_seeds, add)
                    continue
                variant, switch, _ = ROWS[name]
                tid = train_id(variant, seed)
                add(Unit(tid, "train", {name, variant}, seed=seed, deps=["data-train"], phase=phase,
                         params={"variant": variant, "dataset": "train", "lambda_max": None}))
                for task in cfg["tasks"]:
                    for es in eval_seeds:
                        add(Unit(eval_id(name, seed, es, task, cfg["episodes"], False), "eval", {name}, seed=seed,
                                 deps=[tid], phase=phase,
                                 params={"row": name, "variant": variant, "switch": switch, "task": task,
                                         "eval_seed": es, "episodes": cfg["episodes"], "train": tid}))
                if name in HEAD_VARIANTS and switch == "predicted":
                    add(Unit(f"metrics-{variant}-s{seed}-n{cfg['heldout_demos']}", "metrics", {name, "metrics"},
                             seed=seed, deps=[tid, "data-heldout"], phase=phase,
                             params={"variant": variant, "train": tid, "heldout": "data-heldout"}))


def task_data_units(cfg: dict, task: str, add, heldout: bool = True) -> None:
    """data-train-<task> (train_demos demonstrations of the task, or its export in task_datasets_dir)
    and data-heldout-<task> (heldout_demos demonstrations from heldout_seed on)."""
    add(Unit(f"data-train-{task}", "data", {"data"},
             params={"what": f"training set of {task} only", "name": f"train-{task}", "set": "train", "task": task}))
    if heldout:
        add(Unit(f"data-heldout-{task}", "data", {"data", "metrics"},
                 params={"what": f"{cfg['heldout_demos']} held-out demonstrations of {task} (seeds from {cfg['heldout_seed']})",
                         "name": f"heldout-{task}", "set": "heldout", "task": task}))


def plan_per_task(cfg: dict, add) -> None:
    """Per (variant, seed, task): train-<variant>-s<seed>-<task> on data-train-<task>, its evals on
    that task and (variants with a head) metrics-<variant>-s<seed>-<task>-n<N> on data-heldout-<task>."""
    for seed in cfg["seeds"]:
        eval_seeds = cfg["eval_seeds"] or [seed + cfg["eval_seed_offset"]]
        for phase, names in enumerate(PHASES):
            for name in names:
                if name == "lambda":
                    lam_units_per_task(cfg, seed, phase, eval_seeds, add)
                    continue
                variant, switch, _ = ROWS[name]
                for task in cfg["tasks"]:
                    task_data_units(cfg, task, add)
                    tid = train_id(variant, seed, task=task)
                    add(Unit(tid, "train", {name, variant}, seed=seed, deps=[f"data-train-{task}"], phase=phase,
                             params={"variant": variant, "dataset": f"train-{task}", "lambda_max": None, "task": task,
                                     "per_task": True}))
                    for es in eval_seeds:
                        add(Unit(eval_id(name, seed, es, task, cfg["episodes"], True), "eval", {name}, seed=seed,
                                 deps=[tid], phase=phase,
                                 params={"row": name, "variant": variant, "switch": switch, "task": task,
                                         "eval_seed": es, "episodes": cfg["episodes"], "train": tid, "per_task": True}))
                    if name in HEAD_VARIANTS and switch == "predicted":
                        add(Unit(f"metrics-{variant}-s{seed}-{task}-n{cfg['heldout_demos']}", "metrics",
                                 {name, "metrics"}, seed=seed, deps=[tid, f"data-heldout-{task}"], phase=phase,
                                 params={"variant": variant, "train": tid, "heldout": f"data-heldout-{task}",
                                         "task": task, "per_task": True}))


def lam_units_per_task(cfg: dict, seed: int, phase: int, eval_seeds: list[int], add) -> None:
    """lambda_max sensitivity on lambda_task's own model: lambda_default is its sadp model, every other
    value trains train-sadp-s<seed>-<task>-lam<l> on data-train-<task>. (When lambda_task is not one of
    the tasks, its sadp model is a lambda unit: `--only sadp` does not train it.)"""
    task = cfg["lambda_task"]
    task_data_units(cfg, task, add, heldout=False)
    for lam in cfg["lambda_values"]:
        default = abs(lam - cfg["lambda_default"]) < 1e-12
        tid = train_id("sadp", seed, None if default else lam, task=task)
        add(Unit(tid, "train", {"lambda"}, seed=seed, deps=[f"data-train-{task}"], phase=phase,
                 params={"variant": "sadp", "dataset": f"train-{task}", "lambda_max": None if default else lam,
                         "task": task, "per_task": True}))
        for es in eval_seeds:
            add(Unit(f"eval-lambda{lam_name(lam)}-s{seed}-{task}-e{es}-n{cfg['episodes']}", "eval", {"lambda"},
                     seed=seed, deps=[tid], phase=phase,
                     params={"row": f"lambda{lam_name(lam)}", "variant": "sadp", "switch": "predicted", "task": task,
                             "eval_seed": es, "episodes": cfg["episodes"], "train": tid, "lambda_max": lam,
                             "per_task": True}))


def lam_units(cfg: dict, seed: int, phase: int, eval_seeds: list[int], add) -> None:
    ds = cfg["lambda_dataset"]
    if ds == "task":
        add(Unit("data-lambda", "data", {"data", "lambda"},
                 params={"what": f"training set of {cfg['lambda_task']} only", "name": "lambda", "set": "lambda"}))
    for lam in cfg["lambda_values"]:
        if ds == "main" and abs(lam - cfg["lambda_default"]) < 1e-12:
            tid = train_id("sadp", seed)  # the main sadp model is lambda_default on the main set
            add(Unit(tid, "train", {"sadp"}, seed=seed, deps=["data-train"], phase=phase,
                     params={"variant": "sadp", "dataset": "train", "lambda_max": None}))
        else:
            tid = train_id("sadp", seed, lam, ds)
            add(Unit(tid, "train", {"lambda"}, seed=seed, deps=["data-train" if ds == "main" else "data-lambda"],
                     phase=phase, params={"variant": "sadp", "dataset": "train" if ds == "main" else "lambda",
                                          "lambda_max": lam}))
        for es in eval_seeds:
            add(Unit(f"eval-lambda{lam_name(lam)}-{ds}-s{seed}-e{es}-{cfg['lambda_task']}-n{cfg['episodes']}", "eval",
                     {"lambda"}, seed=seed, deps=[tid], phase=phase,
                     params={"row": f"lambda{lam_name(lam)}", "variant": "sadp", "switch": "predicted",
                             "task": cfg["lambda_task"], "eval_seed": es, "episodes": cfg["episodes"], "train": tid,
                             "lambda_max": lam}))


def select(units: list[Unit], only: list[str] | None, seeds: list[int] | None, tasks: list[str] | None) -> list[Unit]:
    """The units in scope plus everything they depend on."""
    by_id = {u.id: u for u in units}
    chosen: set[str] = set()

    def want(u: Unit) -> bool:
        if u.kind == "data":
            return False  # pulled in as dependencies
        if only is not None and not (u.tags & set(only)):
            return False
        if seeds is not None and u.seed not in seeds:
            return False
        # Evaluations on other tasks, and per task every unit of another task's model.
        if tasks is not None and (u.kind == "eval" or u.params.get("per_task")) and u.params["task"] not in tasks:
            return False
        return True

    def pull(uid: str) -> None:
        if uid in chosen:
            return
        chosen.add(uid)
        for d in by_id[uid].deps:
            pull(d)

    for u in units:
        if want(u):
            pull(u.id)
    return [u for u in units if u.id in chosen]
