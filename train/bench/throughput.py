"""Training throughput of the real `fit` loop (default network, batch 128, 512 points).

    .venv/bin/python train/bench/throughput.py [--bf16] [--steps 8] [--threads 2]
    torchrun --standalone --nproc-per-node 2 train/bench/throughput.py --threads 1 [--bf16]

Prints the median samples/s over the steps after the first two (rank 0).
"""
import argparse
import os
import tempfile
from pathlib import Path

import torch.distributed as dist

from sadp_train.fit import TrainConfig, fit
from sadp_train.model import ModelConfig
from sadp_train.synthetic import write_synthetic

ap = argparse.ArgumentParser()
ap.add_argument("--bf16", action="store_true")
ap.add_argument("--steps", type=int, default=8)
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--down-dims", type=int, nargs="+", default=[64, 128, 256])
ap.add_argument("--batch", type=int, default=128)
a = ap.parse_args()
root = Path(os.environ.get("SADP_BENCH_DIR", tempfile.gettempdir())) / "sadp-bench-set"
if int(os.environ.get("RANK", "0")) == 0 and not (root / "manifest.json").exists():
    write_synthetic(root, episodes=24, points=512)
if int(os.environ.get("WORLD_SIZE", "1")) > 1:
    dist.init_process_group("gloo")
    dist.barrier()
out = Path(tempfile.mkdtemp())
res = fit(root, out, TrainConfig(epochs=100, batch_size=a.batch, bf16=a.bf16, max_steps=a.steps, checkpoint_every=10**9),
          ModelConfig(down_dims=tuple(a.down_dims)), progress="none", export=False, threads=a.threads)
if int(os.environ.get("RANK", "0")) == 0:
    sps = sorted(r["samples_per_s"] for r in res.history[2:])
    world = int(os.environ.get("WORLD_SIZE", "1"))
    print(f"world {world} x {a.threads} threads, bf16 {a.bf16}, down_dims {a.down_dims}, batch {a.batch}: "
          f"median {sps[len(sps) // 2]:.1f} samples/s (min {sps[0]:.1f}, max {sps[-1]:.1f}) over {len(sps)} steps")
if dist.is_initialized():
    dist.destroy_process_group()
