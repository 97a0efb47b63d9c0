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

DEFAULTS: dict = {
    # Tasks evaluated (success, continuation metrics): the paper's six simulated tasks.
    "tasks": PAPER_TASKS,
    # Tasks of the training set when the runner generates it (the shipped policy's nine scenes).
    "train_tasks": ALL_TASKS,
    # Training seeds. The model of training seed s is evaluated with `sadp-tui eval --seeds
    # s + eval_seed_offset` (episode e runs scene seed that·100000 + e, disjoint from the
    # demonstrations' generator seeds 0…29 and 1000…1029), or with every one of eval_seeds.
    "seeds": [0, 1, 2],
    "eval_seeds": [],
    "eval_seed_offset": 1,
    "episodes": 20,
    "max_steps": 150,
    "tau": 0.2,
    "train_demos": 30,
    "train_seed": 0,
    "heldout_demos": 30,
    "heldout_seed": 1000,
    # An existing export to train on (the shipped policy's); when it is missing the runner
    # generates train_demos per train task, accepts, queues and exports them under WORK.
    "dataset": "target/default-policy/dataset",
    # sadp-train fit arguments shared by every variant (those of scripts/default-policy.sh) ...
    "fit_args": ["--epochs", "40", "--down-dims", "32", "64", "128", "--lr", "3e-4", "--bf16",
                 "--checkpoint-every", "100"],
    # ... unless match_existing and an [[existing]] sadp bundle is there: then every model is
    # trained like it (its epochs, steps, lr, batch size, bf16 and U-Net widths, read from its
    # policy.json), so the variants differ only in the variant.
    "match_existing": True,
    "lambda_values": [0.05, 0.1, 0.2, 0.5, 1.0],
    "lambda_default": 0.1,
    "lambda_task": "meat_off_grill",
    # "main": the multi-task set (lambda_default reuses the sadp model); "task": a set of
    # train_demos demonstrations of lambda_task only (cheaper: about a ninth of the steps).
    "lambda_dataset": "task",
    "existing": [
        {"variant": "sadp", "seed": 0, "bundle": "policies/default", "run": "target/dp2/run"},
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
    for t in cfg["tasks"] + cfg["train_tasks"] + [cfg["lambda_task"]]:
        if t not in TASK_HEAD:
            raise SystemExit(f"experiments: unknown task {t!r} (known: {', '.join(TASK_HEAD)})")
    if cfg["lambda_dataset"] not in ("main", "task"):
        raise SystemExit(f"experiments: lambda_dataset must be 'main' or 'task', not {cfg['lambda_dataset']!r}")
    return cfg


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
        if self.kind == "train":
            lam = f" lambda_max {lam_name(p['lambda_max'])}" if p.get("lambda_max") is not None else ""
            return f"train {p['variant']} seed {self.seed}{lam}"
        if self.kind == "eval":
            return f"eval {p['row']} (seed {self.seed}, eval seed {p['eval_seed']}) on {p['task']}, {p['episodes']} episodes"
        if self.kind == "metrics":
            return f"continuation metrics + tau sweep of {p['variant']} seed {self.seed}"
        return f"data: {p['what']}"


def train_id(variant: str, seed: int, lam: float | None = None, dataset: str = "main") -> str:
    suffix = "" if lam is None else f"-lam{lam_name(lam)}-{dataset}"
    return f"train-{variant}-s{seed}{suffix}"


def plan_units(cfg: dict) -> list[Unit]:
    """Every unit of the full protocol, in work order."""
    units: dict[str, Unit] = {}
    order: list[str] = []

    def add(u: Unit) -> None:
        if u.id not in units:
            units[u.id] = u
            order.append(u.id)

    add(Unit("data-train", "data", {"data"}, params={"what": "training set", "name": "train"}))
    add(Unit("data-heldout", "data", {"data", "metrics"},
             params={"what": f"{cfg['heldout_demos']} held-out demonstrations per task (seeds from {cfg['heldout_seed']})",
                     "name": "heldout"}))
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
                        add(Unit(f"eval-{name}-s{seed}-e{es}-{task}-n{cfg['episodes']}", "eval", {name}, seed=seed,
                                 deps=[tid], phase=phase,
                                 params={"row": name, "variant": variant, "switch": switch, "task": task,
                                         "eval_seed": es, "episodes": cfg["episodes"], "train": tid}))
                if name in HEAD_VARIANTS and switch == "predicted":
                    add(Unit(f"metrics-{variant}-s{seed}-n{cfg['heldout_demos']}", "metrics", {name, "metrics"},
                             seed=seed, deps=[tid, "data-heldout"], phase=phase,
                             params={"variant": variant, "train": tid}))
    return [units[i] for i in order]


def lam_units(cfg: dict, seed: int, phase: int, eval_seeds: list[int], add) -> None:
    ds = cfg["lambda_dataset"]
    if ds == "task":
        add(Unit("data-lambda", "data", {"data", "lambda"},
                 params={"what": f"training set of {cfg['lambda_task']} only", "name": "lambda"}))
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
        if tasks is not None and u.kind == "eval" and u.params["task"] not in tasks:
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
