"""Per-control-step latency (encoder + 10 denoiser calls, B = 1) of the exported graphs in
onnxruntime against PyTorch eager, for the default and a wider U-Net.

    .venv/bin/python train/bench/latency.py [--threads 2] [--down-dims 64 128 256]
"""
import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from sadp_train.dataset import TrainingSet
from sadp_train.export import Sessions, _normalised_inputs, encoder_io, run_pipeline_ort, write_bundle
from sadp_train.model import ModelConfig, SADPPolicy, n_parameters
from sadp_train.scheduler import DDIM
from sadp_train.synthetic import write_synthetic

ap = argparse.ArgumentParser()
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--down-dims", type=int, nargs="+", default=[64, 128, 256])
ap.add_argument("--reps", type=int, default=30)
a = ap.parse_args()
torch.set_num_threads(a.threads)
tmp = Path(tempfile.mkdtemp())
data = TrainingSet(write_synthetic(tmp / "set", episodes=2, points=512))
cfg = ModelConfig(down_dims=tuple(a.down_dims))
policy = SADPPolicy(cfg).eval()
bundle = write_bundle(policy, data, tmp / "bundle", {})
feeds = {k: v[:1] for k, v in _normalised_inputs(data.raw_batch(np.array([5])), data.normaliser, cfg).items()}
ddim = DDIM()
noise = np.random.default_rng(0).standard_normal((1, 4, 8)).astype(np.float32)
sessions = Sessions(bundle, threads=a.threads)


def ort_step():
    return run_pipeline_ort(sessions, feeds, noise, ddim)[0]


names, _ = encoder_io(cfg)
targs = [torch.from_numpy(feeds[n]) for n in names]


def torch_step():
    with torch.no_grad():
        cond, _ = policy.encoder(*targs)
        return ddim.sample(policy.denoiser, torch.from_numpy(noise), cond)


def timeit(f):
    f(); f()
    ts = []
    for _ in range(a.reps):
        t0 = time.perf_counter(); f(); ts.append(time.perf_counter() - t0)
    ts.sort()
    return ts[len(ts) // 2] * 1000, ts[len(ts) // 10] * 1000


def enc_only():
    sessions.encode(feeds)


film0 = sessions.film_steps([50]) + sessions.encode(feeds)["film_cond"]


def den_only():
    sessions.eps(noise, film0)


o, t = timeit(ort_step), timeit(torch_step)
e, d = timeit(enc_only), timeit(den_only)
print(f"down_dims {a.down_dims} ({n_parameters(policy)/1e6:.2f} M params), threads {a.threads}, B=1: "
      f"control step onnxruntime median {o[0]:.1f} ms (p10 {o[1]:.1f}), PyTorch eager median {t[0]:.1f} ms (p10 {t[1]:.1f}); "
      f"ORT encoder {e[0]:.2f} ms, ORT denoiser call {d[0]:.2f} ms")
