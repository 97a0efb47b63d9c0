"""Time one training step (fwd + bwd + AdamW) of the SADP network on synthetic batches.

    .venv/bin/python train/bench/step_bench.py --batch 128 --down-dims 64 128 256 [--bf16] [--threads 2]
"""
import argparse, time
import torch
from sadp_train.model import ModelConfig, SADPPolicy, n_parameters
from sadp_train.scheduler import DDIM
from sadp_train.losses import focal_loss

ap = argparse.ArgumentParser()
ap.add_argument("--batch", type=int, default=128)
ap.add_argument("--down-dims", type=int, nargs="+", default=[64, 128, 256])
ap.add_argument("--point-channels", type=int, nargs="+", default=[64, 128, 256])
ap.add_argument("--bf16", action="store_true")
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--steps", type=int, default=6)
ap.add_argument("--variant", default="sadp")
a = ap.parse_args()
torch.set_num_threads(a.threads)
torch.manual_seed(0)
cfg = ModelConfig(variant=a.variant, down_dims=tuple(a.down_dims), point_channels=tuple(a.point_channels))
m = SADPPolicy(cfg)
opt = torch.optim.AdamW(m.parameters(), lr=1e-4, betas=(0.95, 0.999), weight_decay=1e-6)
B = a.batch
batch = dict(points=torch.rand(B, 2, 512, 3) * 2 - 1, proprio=torch.rand(B, 2, 20), task_emb=torch.randn(B, 384),
             subgoal_emb=torch.randn(B, 384), subgoal_pos=torch.randint(0, 5, (B,)))
act = torch.rand(B, 4, 8); y = (torch.rand(B) > 0.1).float()
sch = DDIM()
times = []
for i in range(a.steps):
    t0 = time.perf_counter()
    t = torch.randint(0, 100, (B,)); noise = torch.randn_like(act)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=a.bf16):
        eps, logit = m(batch, sch.add_noise(act, noise, t), t)
    loss = torch.nn.functional.mse_loss(eps.float(), noise) + 0.1 * focal_loss(logit.float(), y)
    opt.zero_grad(); loss.backward(); opt.step()
    times.append(time.perf_counter() - t0)
s = sorted(times[1:])[len(times[1:]) // 2]
print(f"params {n_parameters(m)/1e6:.2f}M down_dims {a.down_dims} points {a.point_channels} bf16 {a.bf16} batch {B} threads {a.threads}: "
      f"median {s*1000:.0f} ms/step, {B/s:.0f} samples/s")
