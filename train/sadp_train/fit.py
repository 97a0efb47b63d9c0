"""`sadp-train fit`: the training loop (single process, or DDP under torchrun).

Deterministic for a seed on CPU: the sample order comes from DistributedSampler(seed, epoch), the
diffusion noise and timesteps of step k from a generator seeded with (seed, rank, k), and the
learning rate and lambda are functions of the step. So a run stopped at any checkpoint and
continued with `--resume` takes exactly the same steps as one that was never stopped.

Each encoded observation gets `noise_draws` independent (timestep, noise) draws for the denoiser
loss (the encoder is most of the compute; the condition is repeated). The open-loop gate (gate.py)
runs on held-out episodes at every checkpoint and at the end; its rows go to gate.json, the
progress output, loss_curves.png and the bundle's provenance. `init` warm-starts the weights from a
checkpoint or a bundle (weights.safetensors), with a fresh optimiser and schedule.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F

from sadp_train.corrections import DEFAULT_CORRECTION_WEIGHT, DEFAULT_PRE_INTERVENTION
from sadp_train.dataset import TrainingSet
from sadp_train.ema import EMA
from sadp_train.errors import DatasetError, SadpTrainError
from sadp_train.gate import DEFAULT_TAU, Gate, format_row
from sadp_train.losses import cosine_lr_factor, focal_loss, lambda_at
from sadp_train.model import ModelConfig, SADPPolicy, n_parameters
from sadp_train.scheduler import DDIM

DEFAULT_EPOCHS = 100
# The per-task recipe for 2 CPU cores (docs/PERFORMANCE.md, "Trainer throughput"): each encoded
# observation gets NOISE_DRAWS denoiser samples, from the first DEFAULT_POINTS stored points.
DEFAULT_NOISE_DRAWS = 8
DEFAULT_POINTS = 128
CHECKPOINT = "checkpoint.pt"


@dataclass
class TrainConfig:
    """Optimisation settings (paper Table II and DP3 where the paper is silent)."""

    variant: str = "sadp"
    epochs: int = DEFAULT_EPOCHS
    seed: int = 0
    batch_size: int = 64  # global (observations): split over the DDP processes
    lr: float = 1e-3
    betas: tuple[float, float] = (0.95, 0.999)
    weight_decay: float = 1e-6
    warmup_steps: int = 500  # capped at 5 % of the run for short runs
    lambda_max: float = 0.1
    bf16: bool = False
    checkpoint_every: int = 200
    max_steps: int | None = None  # stop early (as if killed) after this step; for tests
    focal_beta: float = 0.25
    focal_gamma: float = 2.0
    actions: str = "relative"  # relative | absolute (actions.py)
    noise_draws: int = DEFAULT_NOISE_DRAWS  # (timestep, noise) draws per encoded observation
    points: int | None = None  # first N stored points per frame (None: min(DEFAULT_POINTS, stored))
    holdout: int | None = None  # held-out episodes for the gate (None: max(1, 10 %))
    tau: float = DEFAULT_TAU  # the gate's continuation threshold
    init: str | None = None  # warm start: a checkpoint.pt or a bundle folder
    val: str | None = None  # a second training set for the gate
    head_epochs: int = 3000  # the head-only stage at the end (fit_head.py); 0: none
    head_lr: float = 1e-2
    correction_weight: float = DEFAULT_CORRECTION_WEIGHT  # operator frames of corrected episodes (corrections.py)
    pre_intervention: int = DEFAULT_PRE_INTERVENTION  # policy frames before a takeover weighted 0


@dataclass
class FitResult:
    out: Path
    steps: int
    history: list[dict] = field(default_factory=list)
    bundle: Path | None = None
    finished: bool = True
    gates: list[dict] = field(default_factory=list)


def _dist_info() -> tuple[int, int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return world, int(os.environ.get("RANK", "0")), int(os.environ.get("LOCAL_RANK", "0"))


class _Progress:
    """tqdm bar, plain log lines, JSON lines (for sadp-tui train) or nothing; rank 0 only."""

    def __init__(self, mode: str, total: int, start: int, enabled: bool) -> None:
        self.mode = mode if enabled else "none"
        self.total = total
        self.bar = None
        self.every = max(1, total // 100)
        if self.mode == "tqdm":
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=start, unit="step", dynamic_ncols=True, file=sys.stderr)

    def event(self, **kw) -> None:
        if self.mode == "jsonl":
            print(json.dumps(kw), flush=True)
        elif self.mode in ("log", "tqdm") and kw.get("event") == "gate":
            line = f"[gate] step {kw['step']}: {format_row(kw)}"
            if self.bar is not None:
                self.bar.write(line)
            else:
                print(line, flush=True)
        elif self.mode in ("log", "tqdm") and kw.get("event") != "step":
            msg = " ".join(f"{k}={v}" for k, v in kw.items() if k != "event")
            (self.bar.write if self.bar else print)(f"[{kw.get('event')}] {msg}")

    def step(self, row: dict) -> None:
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(ep=row["epoch"], act=f"{row['loss_action']:.4f}", cont=f"{row['loss_cont']:.4f}", sps=f"{row['samples_per_s']:.0f}")
        elif row["step"] % self.every == 0 or row["step"] == self.total:
            if self.mode == "jsonl":
                print(json.dumps({"event": "step", "total": self.total, **row}), flush=True)
            elif self.mode == "log":
                print(f"step {row['step']}/{self.total} epoch {row['epoch']} action {row['loss_action']:.4f} cont {row['loss_cont']:.4f} {row['samples_per_s']:.0f} samples/s", flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _atomic_save(obj, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def write_curves(history: list[dict], out: Path, gates: list[dict] | None = None) -> None:
    """loss_curves.csv (every step) and loss_curves.png (action and continuation loss, lambda, and
    the open-loop gate: first-action error in mm and continuation F1 at each checkpoint)."""
    if not history:
        return
    keys = list(history[0])
    lines = [",".join(keys)] + [",".join(f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in keys) for r in history]
    (out / "loss_curves.csv").write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in history]
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.6))
    for ax, key, title in zip(axes, ("loss_action", "loss_cont", "lambda"), ("action (eps MSE)", "continuation (focal)", "lambda")):
        vals = [r[key] for r in history]
        ax.plot(steps, vals, lw=0.6, alpha=0.5)
        w = max(1, len(vals) // 50)
        if w > 1:
            sm = [sum(vals[max(0, i - w + 1) : i + 1]) / len(vals[max(0, i - w + 1) : i + 1]) for i in range(len(vals))]
            ax.plot(steps, sm, lw=1.2)
        ax.set_title(title)
        ax.set_xlabel("step")
        if key != "lambda" and any(v > 0 for v in vals):
            ax.set_yscale("log")
        elif key == "loss_cont":  # task_only: no continuation head, the loss is 0 throughout
            ax.text(0.5, 0.5, "no continuation loss (no head)", ha="center", va="center", transform=ax.transAxes)
    ax = axes[3]
    ax.set_title("gate (held-out): first action")
    ax.set_xlabel("step")
    if gates:
        gs = [g["step"] for g in gates]
        ax.plot(gs, [g["pos_err_mm_median"] for g in gates], "o-", label="median mm")
        ax.plot(gs, [g["pos_err_mm_p90"] for g in gates], "s--", label="p90 mm")
        ax.set_ylabel("mm")
        ax.set_yscale("log")
        if any("f1_switch" in g for g in gates):
            ax2 = ax.twinx()
            ax2.plot(gs, [g.get("f1_switch", float("nan")) for g in gates], "^-", color="tab:green", label="F1 switch @tau")
            ax2.plot(gs, [g.get("bacc", float("nan")) for g in gates], "v:", color="tab:red", label="BAcc @tau")
            ax2.set_ylim(0, 1)
            ax2.legend(loc="upper right", fontsize=7)
        ax.legend(loc="upper left", fontsize=7)
    else:
        ax.text(0.5, 0.5, "no held-out frames", ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(out / "loss_curves.png", dpi=90)
    plt.close(fig)


def load_init_weights(path: Path) -> tuple[dict, dict]:
    """(EMA state dict, model config dict) of a checkpoint.pt or a bundle folder (weights.safetensors
    + policy.json `network`)."""
    path = Path(path)
    if path.is_dir():
        wpath, pj = path / "weights.safetensors", path / "policy.json"
        if not wpath.is_file() or not pj.is_file():
            raise SadpTrainError(f"--init {path}: a bundle folder needs weights.safetensors and policy.json (bundles before format 2 have no weights)")
        from safetensors.torch import load_file

        weights = {k: v.float() for k, v in load_file(str(wpath)).items()}
        net = dict(json.loads(pj.read_text()).get("network") or {})
        return weights, {k: v for k, v in net.items() if k in ModelConfig.__dataclass_fields__}
    if not path.is_file():
        raise SadpTrainError(f"--init {path}: not found (a checkpoint.pt or a bundle folder)")
    state = torch.load(path, map_location="cpu", weights_only=False)
    if "ema" not in state or "model_cfg" not in state:
        raise SadpTrainError(f"--init {path}: not a checkpoint written by sadp-train fit")
    return state["ema"]["model"], dict(state["model_cfg"])


def weighted_mse(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor, k_draws: int) -> torch.Tensor:
    """The denoiser loss with per-frame weights (corrections.py): the mean squared error of each
    (frame, draw) sample, averaged with its frame's weight; equal weights give the plain mean."""
    per_sample = (pred - target).pow(2).flatten(1).mean(dim=1)
    w = weight.to(per_sample.dtype).repeat_interleave(k_draws) if k_draws > 1 else weight.to(per_sample.dtype)
    return (per_sample * w).sum() / w.sum().clamp_min(1e-12)


def init_chain(path: Path) -> dict:
    """The training chain a warm start continues: `seconds` of training (optimiser steps, gates and
    the head stage) of the runs before this one, how many `runs`, and whether the chain is
    `complete` (false when a run of it was itself a warm start whose time was not recorded)."""
    path = Path(path)
    if path.is_dir():
        prov = dict(json.loads((path / "policy.json").read_text()).get("provenance") or {})
        gates, head, earlier = [prov["gate"]] if prov.get("gate") else [], prov.get("head_stage"), prov.get("init")
        recorded = prov.get("training_chain")
    else:
        state = torch.load(path, map_location="cpu", weights_only=False)
        gates, head, earlier = list(state.get("gates") or []), state.get("head_stage"), (state.get("train_cfg") or {}).get("init")
        recorded = state.get("training_chain")
    if recorded:
        return {"seconds": float(recorded["seconds"]), "runs": int(recorded["runs"]), "complete": bool(recorded["complete"])}
    return {"seconds": run_seconds(gates, head), "runs": 1, "complete": earlier is None}


def run_seconds(gates: list[dict], head_stage: dict | None) -> float:
    """One run's training time: its optimiser steps (the last gate row carries them, resumed runs
    included), every gate's evaluation and the head-only stage."""
    train = float(gates[-1].get("train_seconds", 0.0)) if gates else 0.0
    return train + sum(float(g.get("seconds", 0.0)) for g in gates) + (float(head_stage.get("seconds", 0.0)) if head_stage else 0.0)


def apply_init(model: torch.nn.Module, weights: dict, source: Path) -> None:
    """Load `weights` into `model`; one line naming the first tensor that does not fit."""
    own = model.state_dict()
    for name, value in own.items():
        if name not in weights:
            raise SadpTrainError(f"--init {source}: tensor `{name}` is missing (the network differs: check --variant, --actions, widths)")
        if tuple(weights[name].shape) != tuple(value.shape):
            raise SadpTrainError(f"--init {source}: tensor `{name}` has shape {list(weights[name].shape)}, this network needs {list(value.shape)} "
                                 "(check --variant, --actions, widths)")
    extra = sorted(set(weights) - set(own))
    if extra:
        raise SadpTrainError(f"--init {source}: tensor `{extra[0]}` is not in this network (check --variant)")
    model.load_state_dict({k: weights[k].to(v.dtype) for k, v in own.items()})


def data_from_state(state: dict, checkpoint: Path | str) -> TrainingSet:
    """The training set of a checkpoint, rebuilt with the options it was trained with."""
    opts = state.get("data_cfg")
    if opts is None:
        raise SadpTrainError(f"{checkpoint}: written by a trainer before bundle format 2 (absolute, un-migrated actions); "
                             "retrain it with this sadp-train (`--init` cannot use it either)")
    data = TrainingSet(Path(state["dataset"]), actions=opts["actions"], points=opts["points"], holdout=opts["holdout"],
                       correction_weight=opts.get("correction_weight", DEFAULT_CORRECTION_WEIGHT),
                       pre_intervention=opts.get("pre_intervention", DEFAULT_PRE_INTERVENTION))
    if data.manifest_sha256 != state["manifest_sha256"]:
        raise SadpTrainError(f"{state['dataset']}/manifest.json changed since training (hash differs)")
    return data


def fit(
    dataset: Path,
    out: Path,
    cfg: TrainConfig,
    model_cfg: ModelConfig | None = None,
    resume: bool = False,
    progress: str = "tqdm",
    export: bool = True,
    threads: int | None = None,
    device: str | None = None,
) -> FitResult:
    """Train on `dataset`, write checkpoints and curves to `out`, and the bundle to out/bundle."""
    world, rank, local_rank = _dist_info()
    distributed = world > 1
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    if distributed and not dist.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        dist.init_process_group(backend)
    if dev.type == "cuda" and distributed:
        dev = torch.device("cuda", local_rank)
        torch.cuda.set_device(dev)
    if threads is None:
        local_world = int(os.environ.get("LOCAL_WORLD_SIZE", str(world)))
        threads = max(1, (os.cpu_count() or 1) // max(1, local_world))
    torch.set_num_threads(threads)
    if cfg.noise_draws < 1:
        raise SadpTrainError(f"--noise-draws must be at least 1 (got {cfg.noise_draws})")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / CHECKPOINT

    state = None
    if resume:
        if not ckpt_path.is_file():
            raise SadpTrainError(f"--resume: {ckpt_path} not found")
        state = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        saved_d = {**asdict(TrainConfig()), **state["train_cfg"]}
        saved = TrainConfig(**{**saved_d, "betas": tuple(saved_d["betas"])})
        for name in ("variant", "seed", "batch_size", "lr", "lambda_max", "bf16", "actions", "noise_draws", "points", "holdout",
                     "correction_weight", "pre_intervention"):
            if getattr(saved, name) != getattr(cfg, name):
                raise SadpTrainError(f"--resume: {name} is {getattr(cfg, name)!r} but the checkpoint was trained with {getattr(saved, name)!r}")
        cfg = TrainConfig(**{**asdict(saved), "epochs": cfg.epochs, "max_steps": cfg.max_steps, "checkpoint_every": cfg.checkpoint_every})
        model_cfg = ModelConfig(**state["model_cfg"])

    data = TrainingSet(dataset, actions=cfg.actions, points=cfg.points, points_cap=DEFAULT_POINTS, holdout=cfg.holdout,
                       correction_weight=cfg.correction_weight, pre_intervention=cfg.pre_intervention)
    val = TrainingSet(Path(cfg.val), actions=cfg.actions, points=data.dims["points"], fit_from=data) if cfg.val else None
    dims = data.dims
    init_weights = None
    base = model_cfg or ModelConfig()
    chain_before = {"seconds": 0.0, "runs": 0, "complete": True}
    if state is not None and state.get("chain_before"):
        chain_before = state["chain_before"]
    if cfg.init and state is None:
        init_weights, init_net = load_init_weights(Path(cfg.init))
        chain_before = init_chain(Path(cfg.init))
        # The warm start's widths win (its weights must fit); the data decides the dimensions.
        base = ModelConfig(**{**base.to_dict(), **init_net})
    model_cfg = ModelConfig(**{**base.to_dict(), "variant": cfg.variant, "proprio_dim": dims["proprio"], "action_dim": dims["action"], "text_dim": dims["text"], "n_points": dims["points"]})
    if model_cfg.subgoal_input == "index" and dims["max_subgoal_pos"] >= model_cfg.max_subgoals:
        raise DatasetError(f"subgoal_pos reaches {dims['max_subgoal_pos']}, the sg_index variant supports < {model_cfg.max_subgoals}")

    torch.manual_seed(cfg.seed)
    model = SADPPolicy(model_cfg)
    if init_weights is not None:
        apply_init(model, init_weights, Path(cfg.init))
    model = model.to(dev)
    ema = EMA(model)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay)
    history: list[dict] = []
    gates: list[dict] = []
    head_stage: list[dict | None] = [None]  # the head-only stage's record, once it ran
    step = 0
    if state is not None:
        head_stage[0] = state.get("head_stage")
        model.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        opt.load_state_dict(state["opt"])
        step = int(state["step"])
        history = list(state["history"])
        gates = list(state.get("gates", []))
    train_model = torch.nn.parallel.DistributedDataParallel(model) if distributed else model

    train_rows = torch.from_numpy(data.train_rows)
    if len(train_rows) == 0:
        raise DatasetError(f"{dataset}: no training frames left after holding out {len(data.holdout)} episodes")
    sampler = torch.utils.data.DistributedSampler(range(len(train_rows)), num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed, drop_last=False)
    per_rank_batch = max(1, cfg.batch_size // world)
    steps_per_epoch = math.ceil(len(sampler) / per_rank_batch)
    total = cfg.epochs * steps_per_epoch
    warmup = min(cfg.warmup_steps, max(1, total // 20))
    ddim = DDIM()
    stop_at = min(total, cfg.max_steps) if cfg.max_steps is not None else total
    gate = None
    if rank == 0:
        sources = [(data, data.val_rows)] + ([(val, np.arange(len(val)))] if val is not None else [])
        gate = Gate([(d, r) for d, r in sources if len(r)], data.action_space, tau=cfg.tau)
    prog = _Progress(progress, total, step, enabled=rank == 0)
    k_draws = cfg.noise_draws
    prog.event(event="start", variant=cfg.variant, samples=len(train_rows), episodes=len(data.episodes) - len(data.holdout), steps=total, epochs=cfg.epochs,
               start_step=step, world_size=world, parameters=n_parameters(model), bf16=cfg.bf16, device=str(dev), actions=cfg.actions,
               noise_draws=k_draws, points=dims["points"], holdout_episodes=len(data.holdout), gate_frames=gate.n if gate else 0,
               frames_dropped=data.data_report["frames_dropped"], init=cfg.init)

    def run_gate(after: str | None = None) -> dict | None:
        if not gate or rank != 0:
            return None
        if gates and gates[-1]["step"] == step and gates[-1].get("after") == after:
            return gates[-1]
        t0 = time.perf_counter()
        row = {"step": step, "epoch": step / steps_per_epoch, "train_seconds": train_seconds[0], **({"after": after} if after else {}),
               **gate.evaluate(ema.model, data.normaliser)}
        row["seconds"] = time.perf_counter() - t0
        gates.append(row)
        prog.event(event="gate", **row)
        return row

    def chain() -> dict:
        """This run and the runs it warm-started from (`init_chain`), for the provenance."""
        seconds = run_seconds(gates, head_stage[0])
        return {"seconds": chain_before["seconds"] + seconds, "runs": chain_before["runs"] + 1, "complete": chain_before["complete"],
                "this_run_seconds": seconds}

    def write_gate_json() -> None:
        if rank != 0:
            return
        doc = {"tau": cfg.tau, "frames": gate.n if gate else 0, "holdout_episodes": data.data_report["holdout_episodes"],
               "val": cfg.val, "data_report": data.data_report, "history": gates, "final": gates[-1] if gates else None}
        tmp = out / "gate.json.tmp"
        tmp.write_text(json.dumps(doc, indent=1))
        os.replace(tmp, out / "gate.json")

    def save() -> None:
        if rank == 0:
            _atomic_save({"model": model.state_dict(), "ema": ema.state_dict(), "opt": opt.state_dict(), "step": step,
                          "model_cfg": model_cfg.to_dict(), "train_cfg": asdict(cfg), "history": history, "gates": gates,
                          "data_cfg": data.options(), "data_report": data.data_report,
                          "dataset": str(Path(dataset).resolve()), "manifest_sha256": data.manifest_sha256, "world_size": world,
                          "chain_before": chain_before, "training_chain": chain(),
                          **({"head_stage": head_stage[0]} if head_stage[0] else {})}, ckpt_path)
            write_curves(history, out, gates)
            write_gate_json()

    autocast_dev = "cuda" if dev.type == "cuda" else "cpu"
    g = torch.Generator()
    t_last = time.perf_counter()
    # Wall time spent in optimiser steps by this run and the runs it resumed (gate rows carry it).
    train_seconds = [float(history[-1].get("train_seconds", 0.0)) if history else 0.0]
    while step < stop_at:
        epoch = step // steps_per_epoch
        sampler.set_epoch(epoch)
        order = torch.tensor(list(sampler), dtype=torch.int64)
        for b in range(step - epoch * steps_per_epoch, steps_per_epoch):
            rows = train_rows[order[b * per_rank_batch : (b + 1) * per_rank_batch]]
            batch = {k: v.to(dev) for k, v in data.batch(rows).items()}
            g.manual_seed((cfg.seed * 1_000_003 + rank) * 10_000_019 + step)
            n = rows.shape[0]
            target = batch["action"].repeat_interleave(k_draws, dim=0) if k_draws > 1 else batch["action"]
            t = torch.randint(0, ddim.num_train_timesteps, (n * k_draws,), generator=g).to(dev)
            noise = torch.randn(target.shape, generator=g).to(dev)
            noisy = ddim.add_noise(target, noise, t)
            lr = cfg.lr * cosine_lr_factor(step, total, warmup)
            for group in opt.param_groups:
                group["lr"] = lr
            lam = lambda_at(step, total, cfg.lambda_max)
            with torch.autocast(autocast_dev, dtype=torch.bfloat16, enabled=cfg.bf16):
                eps, logit = train_model(batch, noisy, t, k_draws)
            loss_action = weighted_mse(eps.float(), noise, batch["weight"], k_draws)
            loss_cont = focal_loss(logit.float(), batch["continuation"], cfg.focal_beta, cfg.focal_gamma) if logit is not None else torch.zeros((), device=dev)
            loss = loss_action + lam * loss_cont
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            ema.update(model)
            step += 1
            logged = torch.stack([loss_action.detach(), loss_cont.detach()]).float().cpu()
            if distributed:
                dist.all_reduce(logged)
                logged /= world
            now = time.perf_counter()
            dt = max(1e-9, now - t_last)
            row = {"step": step, "epoch": epoch, "lr": lr, "lambda": lam, "loss_action": float(logged[0]), "loss_cont": float(logged[1]),
                   "loss_total": float(logged[0] + lam * logged[1]), "samples_per_s": n * world / dt,
                   "denoiser_samples_per_s": n * k_draws * world / dt}
            train_seconds[0] += dt
            row["train_seconds"] = train_seconds[0]
            history.append(row)
            prog.step(row)
            if not math.isfinite(row["loss_total"]):
                prog.close()
                raise SadpTrainError(f"loss became {row['loss_total']} at step {step} (epoch {epoch}); try a lower --lr")
            if step % cfg.checkpoint_every == 0 or step == stop_at:
                run_gate()
                save()
            t_last = time.perf_counter()  # the gate and the checkpoint do not count as training time
            if step >= stop_at:
                break
    prog.close()
    finished = step >= total
    result = FitResult(out=out, steps=step, history=history, finished=finished)
    if rank == 0:
        gate_fit = run_gate()
        if finished and cfg.head_epochs > 0 and model_cfg.has_head and head_stage[0] is None:
            from sadp_train.fit_head import copy_head, fit_head_on

            head_stage[0] = fit_head_on(ema.model, data, epochs=cfg.head_epochs, lr=cfg.head_lr, progress=progress == "tqdm")
            raw = model.module if hasattr(model, "module") else model
            weights = raw.state_dict()
            copy_head(ema.model, weights)
            raw.load_state_dict(weights)
            prog.event(event="head_stage", **head_stage[0])
            run_gate(after="head_stage")
        save()
        result.gates = gates
        prog.event(event="checkpoint", path=str(ckpt_path), step=step)
        if finished and export:
            from sadp_train.export import write_bundle

            provenance = {"dataset": str(Path(dataset).resolve()), "dataset_manifest_sha256": data.manifest_sha256, "epochs": cfg.epochs,
                          "steps": step, "seed": cfg.seed, "batch_size": cfg.batch_size, "lr": cfg.lr, "lambda_max": cfg.lambda_max,
                          "bf16": cfg.bf16, "world_size": world, "actions": cfg.actions, "noise_draws": k_draws, "points": dims["points"],
                          "init": str(cfg.init) if cfg.init else None, "val": cfg.val,
                          "final_loss_action": history[-1]["loss_action"] if history else None,
                          "final_loss_cont": history[-1]["loss_cont"] if history else None,
                          "data_report": data.data_report, "gate": gates[-1] if gates else None,
                          "training_chain": chain()}
            if head_stage[0]:
                prov_gate_fit = next((g for g in reversed(gates) if g.get("after") is None), gate_fit)
                provenance.update({"head_stage": head_stage[0], "gate_fit": prov_gate_fit})
            result.bundle = write_bundle(ema.model.cpu(), data, out / "bundle", provenance, seed=cfg.seed)
            prog.event(event="bundle", path=str(result.bundle))
        prog.event(event="done", step=step, finished=finished)
    if distributed:
        dist.barrier()
    return result


def fit_from_args(args) -> FitResult:
    """The `fit` subcommand."""
    if args.epochs is not None and args.epochs < 1:
        raise SadpTrainError(f"--epochs must be at least 1 (got {args.epochs})")
    cfg = TrainConfig(variant=args.variant, epochs=args.epochs or DEFAULT_EPOCHS, seed=args.seed, bf16=args.bf16)
    for name in ("lambda_max", "batch_size", "lr", "checkpoint_every", "max_steps", "actions", "noise_draws", "points", "holdout", "tau", "head_epochs",
                 "correction_weight", "pre_intervention"):
        val = getattr(args, name, None)
        if val is not None:
            setattr(cfg, name, val)
    cfg.init = str(args.init) if getattr(args, "init", None) else None
    cfg.val = str(args.val) if getattr(args, "val", None) else None
    model_cfg = ModelConfig.tiny() if args.tiny else ModelConfig()
    if args.down_dims:
        model_cfg = ModelConfig(**{**model_cfg.to_dict(), "down_dims": tuple(args.down_dims)})
    try:
        return fit(args.dataset, args.out, cfg, model_cfg, resume=args.resume, progress=args.progress, export=not args.no_export,
                   threads=args.threads, device=args.device)
    finally:
        if dist.is_initialized():
            dist.destroy_process_group()
