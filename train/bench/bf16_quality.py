"""Does bf16 autocast keep quality? Same seed, same steps, fp32 vs bf16: final losses and the
error of DDIM-sampled action chunks (EMA weights, fp32 inference) against the data.

    .venv/bin/python train/bench/bf16_quality.py [--epochs 20] [--points 64] [--threads 2]
"""
import argparse
import tempfile
from pathlib import Path

import torch

from sadp_train.dataset import TrainingSet
from sadp_train.fit import TrainConfig, fit
from sadp_train.model import ModelConfig, SADPPolicy
from sadp_train.scheduler import DDIM
from sadp_train.synthetic import write_synthetic

ap = argparse.ArgumentParser()
ap.add_argument("--epochs", type=int, default=20)
ap.add_argument("--points", type=int, default=64)
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--lr", type=float, default=1e-3)
a = ap.parse_args()
tmp = Path(tempfile.mkdtemp())
root = write_synthetic(tmp / "set", episodes=24, points=a.points, seed=5)
data = TrainingSet(root)
rows = torch.arange(0, len(data), max(1, len(data) // 128))
for bf16 in (False, True):
    res = fit(root, tmp / f"run{bf16}", TrainConfig(epochs=a.epochs, batch_size=64, lr=a.lr, bf16=bf16, seed=1, checkpoint_every=10**9),
              ModelConfig(n_points=a.points), progress="none", export=False, threads=a.threads)
    state = torch.load(tmp / f"run{bf16}" / "checkpoint.pt", weights_only=False)
    policy = SADPPolicy(ModelConfig(**state["model_cfg"])).eval()
    policy.load_state_dict(state["ema"]["model"])
    b = data.batch(rows)
    with torch.no_grad():
        cond, logit = policy.encoder(b["points"], b["proprio"], b["task_emb"], b["subgoal_emb"])
        x = DDIM().sample(policy.denoiser, torch.randn(b["action"].shape, generator=torch.Generator().manual_seed(0)), cond)
    mse = float(((x - b["action"]) ** 2).mean())
    p = torch.sigmoid(logit)
    y = b["continuation"]
    bacc = 0.5 * (float(((p < 0.2) & (y == 0)).sum() / max(1, int((y == 0).sum()))) + float(((p >= 0.2) & (y == 1)).sum() / max(1, int((y == 1).sum()))))
    h = res.history
    m = lambda k: sum(r[k] for r in h[-20:]) / 20
    sps = sorted(r["samples_per_s"] for r in h[2:])[len(h[2:]) // 2]
    print(f"bf16 {bf16}: {len(h)} steps, last-20 loss_action {m('loss_action'):.4f} loss_cont {m('loss_cont'):.4f}, "
          f"sampled-action MSE (normalised) {mse:.4f}, continuation BAcc@0.2 {bacc:.3f}, median {sps:.0f} samples/s", flush=True)
