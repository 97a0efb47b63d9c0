"""Training throughput of today's recipe against the per-task recipe, in ONE run (same machine,
same threads, same data), through the real `fit` loop.

    .venv/bin/python train/bench/recipe.py DATASET [--threads 1] [--steps 12]

Each configuration runs `--steps` optimiser steps (checkpoint and gate off); the figures are the
median over the steps after the first two: observations/s (encoded samples) and denoiser
samples/s (observations x noise draws).
"""
import argparse
import json
import tempfile
from pathlib import Path

from sadp_train.fit import TrainConfig, fit
from sadp_train.model import ModelConfig

ap = argparse.ArgumentParser()
ap.add_argument("dataset", type=Path)
ap.add_argument("--threads", type=int, default=1)
ap.add_argument("--steps", type=int, default=12)
ap.add_argument("--only", default=None, help="comma-separated configuration names")
a = ap.parse_args()

today = dict(train=dict(batch_size=128, lr=1e-4, noise_draws=1, points=512, actions="absolute"), model=dict(down_dims=(64, 128, 256), step_embed_dim=128))
CONFIGS = {
    "today (K=1, 512 points, [64,128,256], fp32, batch 128)": today,
    "today + bf16": dict(train={**today["train"], "bf16": True}, model=today["model"]),
    "recipe (defaults: see fit.py)": dict(train={}, model={}),
    "recipe + bf16": dict(train={"bf16": True}, model={}),
}
rows = []
for name, c in CONFIGS.items():
    if a.only and not any(k in name for k in a.only.split(",")):
        continue
    cfg = TrainConfig(epochs=100, max_steps=a.steps, checkpoint_every=10**9, holdout=0, **c["train"])
    mcfg = ModelConfig(**c["model"])
    res = fit(a.dataset, Path(tempfile.mkdtemp()), cfg, mcfg, progress="none", export=False, threads=a.threads)
    h = res.history[2:]
    obs = sorted(r["samples_per_s"] for r in h)[len(h) // 2]
    den = sorted(r["denoiser_samples_per_s"] for r in h)[len(h) // 2]
    import torch
    st = torch.load(res.out / "checkpoint.pt", weights_only=False)
    row = {"config": name, "batch": cfg.batch_size, "noise_draws": cfg.noise_draws, "points": st["model_cfg"]["n_points"],
           "down_dims": st["model_cfg"]["down_dims"], "kernel": st["model_cfg"]["kernel"], "bf16": cfg.bf16,
           "obs_per_s": round(obs, 1), "denoiser_samples_per_s": round(den, 1), "s_per_step": round(cfg.batch_size / obs, 3)}
    rows.append(row)
    print(json.dumps(row), flush=True)
print(f"threads {a.threads}, {a.steps} steps each, dataset {a.dataset}")
