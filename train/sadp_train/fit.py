"""`sadp-train fit`: the training loop (single process, or DDP under torchrun).

Deterministic for a seed on CPU: the sample order comes from DistributedSampler(seed, epoch), the
diffusion noise and timesteps of step k from a generator seeded with (seed, rank, k), and the
learning rate and lambda are functions of the step. So a run stopped at any checkpoint and
continued with `--resume` takes exactly the same steps as one that was never stopped.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
import torch.distributed as dist
import torch.nn.functional as F

from sadp_train.dataset import TrainingSet
from sadp_train.ema import EMA
from sadp_train.errors import DatasetError, SadpTrainError
from sadp_train.losses import cosine_lr_factor, focal_loss, lambda_at
from sadp_train.model import ModelConfig, SADPPolicy, n_parameters
from sadp_train.scheduler import DDIM

DEFAULT_EPOCHS = 100
CHECKPOINT = "checkpoint.pt"


@dataclass
class TrainConfig:
    """Optimisation settings (paper Table II and DP3 where the paper is silent)."""

    variant: str = "sadp"
    epochs: int = DEFAULT_EPOCHS
    seed: int = 0
    batch_size: int = 128  # global: split over the DDP processes
    lr: float = 1e-4
    betas: tuple[float, float] = (0.95, 0.999)
    weight_decay: float = 1e-6
    warmup_steps: int = 500  # capped at 5 % of the run for short runs
    lambda_max: float = 0.1
    bf16: bool = False
    checkpoint_every: int = 200
    max_steps: int | None = None  # stop early (as if killed) after this step; for tests
    focal_beta: float = 0.25
    focal_gamma: float = 2.0


@dataclass
class FitResult:
    out: Path
    steps: int
    history: list[dict] = field(default_factory=list)
    bundle: Path | None = None
    finished: bool = True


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


def write_curves(history: list[dict], out: Path) -> None:
    """loss_curves.csv (every step) and loss_curves.png (action and continuation loss)."""
    if not history:
        return
    keys = list(history[0])
    lines = [",".join(keys)] + [",".join(f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in keys) for r in history]
    (out / "loss_curves.csv").write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in history]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, key, title in zip(axes, ("loss_action", "loss_cont", "lambda"), ("action (eps MSE)", "continuation (focal)", "lambda")):
        vals = [r[key] for r in history]
        ax.plot(steps, vals, lw=0.6, alpha=0.5)
        w = max(1, len(vals) // 50)
        if w > 1:
            sm = [sum(vals[max(0, i - w + 1) : i + 1]) / len(vals[max(0, i - w + 1) : i + 1]) for i in range(len(vals))]
            ax.plot(steps, sm, lw=1.2)
        ax.set_title(title)
        ax.set_xlabel("step")
        if key != "lambda":
            ax.set_yscale("log")
    fig.tight_layout()
    fig.savefig(out / "loss_curves.png", dpi=90)
    plt.close(fig)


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
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / CHECKPOINT

    state = None
    if resume:
        if not ckpt_path.is_file():
            raise SadpTrainError(f"--resume: {ckpt_path} not found")
        state = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        saved = TrainConfig(**{**state["train_cfg"], "betas": tuple(state["train_cfg"]["betas"])})
        for name in ("variant", "seed", "batch_size", "lr", "lambda_max", "bf16"):
            if getattr(saved, name) != getattr(cfg, name):
                raise SadpTrainError(f"--resume: {name} is {getattr(cfg, name)!r} but the checkpoint was trained with {getattr(saved, name)!r}")
        cfg = TrainConfig(**{**asdict(saved), "epochs": cfg.epochs, "max_steps": cfg.max_steps, "checkpoint_every": cfg.checkpoint_every})
        model_cfg = ModelConfig(**state["model_cfg"])

    data = TrainingSet(dataset)
    dims = data.dims
    base = model_cfg or ModelConfig()
    model_cfg = ModelConfig(**{**base.to_dict(), "variant": cfg.variant, "proprio_dim": dims["proprio"], "action_dim": dims["action"], "text_dim": dims["text"], "n_points": dims["points"]})
    if model_cfg.subgoal_input == "index" and dims["max_subgoal_pos"] >= model_cfg.max_subgoals:
        raise DatasetError(f"subgoal_pos reaches {dims['max_subgoal_pos']}, the sg_index variant supports < {model_cfg.max_subgoals}")

    torch.manual_seed(cfg.seed)
    model = SADPPolicy(model_cfg).to(dev)
    ema = EMA(model)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay)
    history: list[dict] = []
    step = 0
    if state is not None:
        model.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        opt.load_state_dict(state["opt"])
        step = int(state["step"])
        history = list(state["history"])
    train_model = torch.nn.parallel.DistributedDataParallel(model) if distributed else model

    sampler = torch.utils.data.DistributedSampler(range(len(data)), num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed, drop_last=False)
    per_rank_batch = max(1, cfg.batch_size // world)
    steps_per_epoch = math.ceil(len(sampler) / per_rank_batch)
    total = cfg.epochs * steps_per_epoch
    warmup = min(cfg.warmup_steps, max(1, total // 20))
    ddim = DDIM()
    stop_at = min(total, cfg.max_steps) if cfg.max_steps is not None else total
    prog = _Progress(progress, total, step, enabled=rank == 0)
    prog.event(event="start", variant=cfg.variant, samples=len(data), episodes=len(data.episodes), steps=total, epochs=cfg.epochs,
               start_step=step, world_size=world, parameters=n_parameters(model), bf16=cfg.bf16, device=str(dev))

    def save() -> None:
        if rank == 0:
            _atomic_save({"model": model.state_dict(), "ema": ema.state_dict(), "opt": opt.state_dict(), "step": step,
                          "model_cfg": model_cfg.to_dict(), "train_cfg": asdict(cfg), "history": history,
                          "dataset": str(Path(dataset).resolve()), "manifest_sha256": data.manifest_sha256, "world_size": world}, ckpt_path)
            write_curves(history, out)

    autocast_dev = "cuda" if dev.type == "cuda" else "cpu"
    g = torch.Generator()
    t_last = time.perf_counter()
    while step < stop_at:
        epoch = step // steps_per_epoch
        sampler.set_epoch(epoch)
        order = torch.tensor(list(sampler), dtype=torch.int64)
        for b in range(step - epoch * steps_per_epoch, steps_per_epoch):
            rows = order[b * per_rank_batch : (b + 1) * per_rank_batch]
            batch = {k: v.to(dev) for k, v in data.batch(rows).items()}
            g.manual_seed((cfg.seed * 1_000_003 + rank) * 10_000_019 + step)
            n = rows.shape[0]
            t = torch.randint(0, ddim.num_train_timesteps, (n,), generator=g).to(dev)
            noise = torch.randn(batch["action"].shape, generator=g).to(dev)
            noisy = ddim.add_noise(batch["action"], noise, t)
            lr = cfg.lr * cosine_lr_factor(step, total, warmup)
            for group in opt.param_groups:
                group["lr"] = lr
            lam = lambda_at(step, total, cfg.lambda_max)
            with torch.autocast(autocast_dev, dtype=torch.bfloat16, enabled=cfg.bf16):
                eps, logit = train_model(batch, noisy, t)
            loss_action = F.mse_loss(eps.float(), noise)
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
            row = {"step": step, "epoch": epoch, "lr": lr, "lambda": lam, "loss_action": float(logged[0]), "loss_cont": float(logged[1]),
                   "loss_total": float(logged[0] + lam * logged[1]), "samples_per_s": n * world / max(1e-9, now - t_last)}
            t_last = now
            history.append(row)
            prog.step(row)
            if not math.isfinite(row["loss_total"]):
                prog.close()
                raise SadpTrainError(f"loss became {row['loss_total']} at step {step} (epoch {epoch}); try a lower --lr")
            if step % cfg.checkpoint_every == 0 or step == stop_at:
                save()
            if step >= stop_at:
                break
    prog.close()
    finished = step >= total
    result = FitResult(out=out, steps=step, history=history, finished=finished)
    if rank == 0:
        save()
        prog.event(event="checkpoint", path=str(ckpt_path), step=step)
        if finished and export:
            from sadp_train.export import write_bundle

            provenance = {"dataset": str(Path(dataset).resolve()), "dataset_manifest_sha256": data.manifest_sha256, "epochs": cfg.epochs,
                          "steps": step, "seed": cfg.seed, "batch_size": cfg.batch_size, "lr": cfg.lr, "lambda_max": cfg.lambda_max,
                          "bf16": cfg.bf16, "world_size": world,
                          "final_loss_action": history[-1]["loss_action"] if history else None,
                          "final_loss_cont": history[-1]["loss_cont"] if history else None}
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
    for name in ("lambda_max", "batch_size", "lr", "checkpoint_every", "max_steps"):
        val = getattr(args, name)
        if val is not None:
            setattr(cfg, name, val)
    model_cfg = ModelConfig.tiny() if args.tiny else ModelConfig()
    if args.down_dims:
        model_cfg = ModelConfig(**{**model_cfg.to_dict(), "down_dims": tuple(args.down_dims)})
    try:
        return fit(args.dataset, args.out, cfg, model_cfg, resume=args.resume, progress=args.progress, export=not args.no_export,
                   threads=args.threads, device=args.device)
    finally:
        if dist.is_initialized():
            dist.destroy_process_group()
