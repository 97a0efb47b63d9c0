"""The head-only stage for the continuation head: the end of every `fit` (`--head-epochs`,
default 3000; 0 turns it off) and `sadp-train fit-head` on an existing checkpoint.

The paper trains the head jointly with the denoiser for 2000 epochs (lambda ramped 0 → 0.1 over
the first half). A CPU-sized run (tens of epochs) leaves the jointly trained head nearly flat while
the action branch is already usable. This stage freezes the whole network, computes the head's
input (the global condition c, or [c; subgoal] for `no_sg_action`) for every training frame with
the EMA weights, and fits the head's linear layer alone on those features with the paper's focal
loss (beta 0.25, gamma 2). Only `encoder.head` changes, in both the EMA and the raw weights; the
checkpoint records the stage (epochs, lr, loss before and after) and `export` copies that record
into the bundle's provenance. It is a deviation from the paper's joint training and is reported
as such (docs/RESULTS.md). Measured on put_item_in_drawer (warm-started 30 epochs), held-out
frames at the paper's tau 0.2: switch F1 0.00 → 0.86, median p_t at boundaries 0.44 → 0.11.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import torch

from sadp_train.dataset import TrainingSet
from sadp_train.errors import SadpTrainError
from sadp_train.losses import focal_loss
from sadp_train.model import ModelConfig, SADPPolicy, subgoal_arg


@torch.no_grad()
def head_features(policy: SADPPolicy, data: TrainingSet, chunk: int = 512, progress: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """(head inputs [N, D], continuation labels [N]) for every frame of `data`."""
    from tqdm import tqdm

    feats, labels = [], []
    train = torch.from_numpy(data.train_rows)  # the held-out episodes stay out of this stage too
    n = len(train)
    for start in tqdm(range(0, n, chunk), desc="head features", unit="chunk", disable=not progress):
        rows = train[start : min(n, start + chunk)]
        batch = data.batch(rows)
        _, head_in = policy.encoder.features(batch["points"], batch["proprio"], batch["task_emb"], subgoal_arg(policy.cfg, batch))
        feats.append(head_in)
        labels.append(batch["continuation"].float())
    return torch.cat(feats), torch.cat(labels)


DEFAULT_HEAD_EPOCHS = 3000
DEFAULT_HEAD_LR = 1e-2


def fit_head_on(policy: SADPPolicy, data: TrainingSet, epochs: int = DEFAULT_HEAD_EPOCHS, lr: float = DEFAULT_HEAD_LR,
                progress: bool = True) -> dict:
    """Fit `policy.encoder.head` alone (in place) on the frozen features of `data`'s training rows.

    Full-batch Adam on the focal loss. A CPU-length joint run leaves the head's logits small (p_t
    near 0.5 at boundaries although the features separate them); thousands of cheap full-batch
    steps on the cached features give the margins the paper's 2000 joint epochs would. Returns the
    stage's record (epochs, lr, frames, loss before and after, mean p_t per class, seconds)."""
    from tqdm import tqdm

    if epochs < 1:
        raise SadpTrainError(f"head stage: epochs must be at least 1 (got {epochs})")
    t0 = time.perf_counter()
    was_training = policy.training
    policy.eval()
    x, y = head_features(policy, data, progress=progress)
    head = policy.encoder.head
    x, y = x.to(next(head.parameters()).device), y.to(next(head.parameters()).device)
    with torch.no_grad():
        before = float(focal_loss(head(x).squeeze(-1), y))
    params = list(head.parameters())
    needs = [q.requires_grad for q in params]  # an EMA copy's parameters do not require grad
    for q in params:
        q.requires_grad_(True)
    opt = torch.optim.Adam(params, lr=lr)
    try:
        with torch.enable_grad():
            for epoch in tqdm(range(epochs), desc="head", unit="epoch", disable=not progress):
                opt.zero_grad()
                loss = focal_loss(head(x).squeeze(-1), y)
                loss.backward()
                opt.step()
                value = float(loss.detach())
                if not math.isfinite(value):
                    raise SadpTrainError(f"head loss became {value} at epoch {epoch}; try a lower --lr")
    finally:
        for q, r in zip(params, needs):
            q.requires_grad_(r)
    with torch.no_grad():
        logit = head(x).squeeze(-1)
        p = torch.sigmoid(logit)
        after = float(focal_loss(logit, y))
    policy.train(was_training)
    return {"epochs": epochs, "lr": lr, "frames": int(len(y)), "loss_before": before, "loss_after": after,
            "p_boundary_mean": float(p[y == 0].mean()) if bool((y == 0).any()) else None,
            "p_continue_mean": float(p[y == 1].mean()) if bool((y == 1).any()) else None,
            "seconds": time.perf_counter() - t0}


def copy_head(src: SADPPolicy, dst_weights: dict) -> None:
    """Write `src`'s head tensors into a state dict (the raw or the EMA weights of a checkpoint)."""
    for k, v in src.encoder.head.state_dict().items():
        dst_weights[f"encoder.head.{k}"] = v.detach().clone()


def fit_head(checkpoint: Path, out: Path, epochs: int = DEFAULT_HEAD_EPOCHS, lr: float = DEFAULT_HEAD_LR, threads: int | None = None,
             progress: bool = True) -> dict:
    """Fit the continuation head of `checkpoint` on frozen features; write the result to `out`."""
    if threads:
        torch.set_num_threads(threads)
    if not Path(checkpoint).is_file():
        raise SadpTrainError(f"{checkpoint}: checkpoint not found")
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    cfg = ModelConfig(**state["model_cfg"])
    if not cfg.has_head:
        raise SadpTrainError(f"{checkpoint}: variant {cfg.variant} has no continuation head")
    if epochs < 1:
        raise SadpTrainError(f"--epochs must be at least 1 (got {epochs})")
    from sadp_train.fit import data_from_state

    data = data_from_state(state, checkpoint)
    policy = SADPPolicy(cfg)
    policy.load_state_dict(state["ema"]["model"])
    record = fit_head_on(policy, data, epochs=epochs, lr=lr, progress=progress)
    for weights in (state["ema"]["model"], state["model"]):
        copy_head(policy, weights)
    state["head_stage"] = record
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(out)
    return record


def fit_head_bundle(bundle: Path, dataset: Path, out: Path, epochs: int = DEFAULT_HEAD_EPOCHS, lr: float = DEFAULT_HEAD_LR,
                    threads: int | None = None, progress: bool = True) -> dict:
    """The head-only stage on a shipped bundle (its weights.safetensors) and the training set it was
    trained on (`dataset`, regenerated if need be: its normaliser must be the bundle's, checked to
    1e-6); the bundle is written again to `out` with the new head, its provenance kept and extended
    by `head_stage`, `gate` (the held-out gate after the stage) and `gate_fit` (the bundle's)."""
    import json

    import numpy as np

    from sadp_train.export import write_bundle
    from sadp_train.fit import apply_init, load_init_weights
    from sadp_train.gate import DEFAULT_TAU, Gate

    if threads:
        torch.set_num_threads(threads)
    bundle, out = Path(bundle), Path(out)
    if out.resolve() == bundle.resolve():
        raise SadpTrainError(f"{out}: write the new bundle to another folder than {bundle}")
    weights, net = load_init_weights(bundle)
    meta = json.loads((bundle / "policy.json").read_text())
    cfg = ModelConfig(**net)
    if not cfg.has_head:
        raise SadpTrainError(f"{bundle}: variant {cfg.variant} has no continuation head")
    prov = dict(meta.get("provenance") or {})
    holdout = len((prov.get("data_report") or {}).get("holdout_episodes") or []) or None
    data = TrainingSet(Path(dataset), actions=prov.get("actions") or "relative", points=cfg.n_points, holdout=holdout)
    for part in ("proprio", "action", "points"):
        want = meta["normaliser"][part]
        got = data.normaliser[part].to_json()
        for key in ("min", "max"):
            if not np.allclose(np.asarray(want[key]), np.asarray(got[key]), atol=1e-6, rtol=0):
                raise SadpTrainError(f"{dataset}: its {part} normaliser ({key}) differs from {bundle}'s: not the set the bundle was trained on")
    policy = SADPPolicy(cfg)
    apply_init(policy, weights, bundle)
    policy.eval()
    record = fit_head_on(policy, data, epochs=epochs, lr=lr, progress=progress)
    prov["head_stage"] = {**record, "bundle": str(bundle.resolve()), "dataset": str(Path(dataset).resolve())}
    if len(data.val_rows):
        gate = Gate([(data, data.val_rows)], data.action_space, tau=(prov.get("gate") or {}).get("tau", DEFAULT_TAU))
        prov["gate_fit"] = prov.get("gate")
        prov["gate"] = {"step": (prov.get("gate") or {}).get("step"), "after": "head_stage", **gate.evaluate(policy, data.normaliser)}
    for k in ("tau_choice", "git_revision", "sadp_train_version", "created"):
        prov.pop(k, None)  # written again by write_bundle
    write_bundle(policy, data, out, prov, seed=int(prov.get("seed", 0)))
    return record
