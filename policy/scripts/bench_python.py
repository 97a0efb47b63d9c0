"""The control step of the policy in PyTorch eager and in onnxruntime-Python, on the same weights
as the bundle the Rust bench runs (the checkpoint's EMA weights, from which the bundle was
exported), plus the floor that the model's bytes and FLOPs give on this CPU.

Step = FPS of the new observation's cloud (the older one is cached, as in the Rust runtime) +
normalise + encoder + 10 DDIM denoiser calls + the switch test. Prints one line per runtime.

    .venv/bin/python policy/scripts/bench_python.py --bundle DIR --checkpoint CKPT [--threads 1 2]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch


def fps(points: np.ndarray, n: int) -> np.ndarray:
    """sadp_core::farthest_point_sample (deterministic start at point 0), vectorised."""
    if len(points) <= n:
        return points[np.arange(n) % len(points)]
    d = np.full(len(points), np.inf, dtype=np.float32)
    idx = np.empty(n, dtype=np.int64)
    cur = 0
    for i in range(n):
        idx[i] = cur
        diff = points - points[cur]
        d = np.minimum(d, np.einsum("ij,ij->i", diff, diff))
        cur = int(np.argmax(d))
    return points[idx]


def clouds(count: int, n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    base = rng.normal(0, 0.05, (n, 3)).astype(np.float32) + np.array([0.0, 0.45, 0.05], np.float32)
    return [base + rng.normal(0, 0.002, (n, 3)).astype(np.float32) for _ in range(count)]


def stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return f"median {np.median(a):.3f} ms  p99 {np.percentile(a, 99):.3f} ms  (n={len(a)})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bundle", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--points", type=int, default=1024, help="raw points per observation before FPS")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    import onnxruntime as ort
    from sadp_train.model import ModelConfig, SADPPolicy, n_parameters, subgoal_arg  # noqa: F401
    from sadp_train.scheduler import DDIM

    pj = json.loads((args.bundle / "policy.json").read_text())
    state = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    cfg = ModelConfig(**state["model_cfg"])
    policy = SADPPolicy(cfg)
    policy.load_state_dict(state["ema"]["model"])
    policy.eval()
    nz = pj["normaliser"]
    lo = {k: np.asarray(nz[k]["min"], np.float32) for k in ("points", "proprio", "action")}
    hi = {k: np.asarray(nz[k]["max"], np.float32) for k in ("points", "proprio", "action")}
    norm = lambda x, k: (2.0 * (x - lo[k]) / (hi[k] - lo[k]) - 1.0).astype(np.float32)  # noqa: E731
    ddim = DDIM()
    pool = clouds(16, args.points)
    proprio = np.zeros((1, 2, cfg.proprio_dim), np.float32)
    emb = np.random.default_rng(1).normal(0, 0.05, (1, cfg.text_dim)).astype(np.float32)
    results = {}

    def run(name: str, threads: int, encode, denoise) -> None:
        cache: dict[int, np.ndarray] = {}
        noise_gen = torch.Generator().manual_seed(0)
        times, model = [], []
        for step in range(args.steps + 20):
            t0 = time.perf_counter()
            pts = []
            for j in (step, step + 1):  # history [previous, new]; the previous is cached
                if j not in cache:
                    cache[j] = norm(fps(pool[j % len(pool)], cfg.n_points), "points")
                pts.append(cache[j])
            cache.pop(step - 1, None)
            feeds = {"points": np.stack(pts)[None], "proprio": norm(proprio, "proprio"), "task_emb": emb}
            if cfg.subgoal_input == "text":
                feeds["subgoal_emb"] = emb
            elif cfg.subgoal_input == "index":
                feeds["subgoal_pos"] = np.zeros(1, np.int64)
            t1 = time.perf_counter()
            cond, cont = encode(feeds)
            x = torch.randn((1, cfg.horizon, cfg.action_dim), generator=noise_gen)
            for t in ddim.timesteps:
                x = ddim.step(denoise(x, t, cond), t, x)
            action = (x.numpy() + 1.0) / 2.0 * (hi["action"] - lo["action"]) + lo["action"]
            _switch = cont is not None and float(np.asarray(cont).reshape(-1)[0]) < pj["tau"]
            assert np.isfinite(action).all()
            t2 = time.perf_counter()
            if step >= 20:
                times.append((t2 - t0) * 1e3)
                model.append((t2 - t1) * 1e3)
        results[f"{name} threads={threads}"] = {"median_ms": float(np.median(times)), "p99_ms": float(np.percentile(times, 99)),
                                                "model_median_ms": float(np.median(model)), "model_p99_ms": float(np.percentile(model, 99))}
        print(f"{name:<22} threads={threads}  {stats(times)}; model only (encoder + 10 denoiser + DDIM): {stats(model)}", flush=True)

    names = ["points", "proprio", "task_emb"] + {"text": ["subgoal_emb"], "index": ["subgoal_pos"], "none": []}[cfg.subgoal_input]
    for threads in args.threads:
        torch.set_num_threads(threads)

        def t_encode(feeds):
            with torch.no_grad():
                cond, logit = policy.encoder(*[torch.from_numpy(feeds[n]) for n in names])
            return cond, (torch.sigmoid(logit).numpy() if logit is not None else None)

        def t_denoise(x, t, cond):
            with torch.no_grad():
                return policy.denoiser(x, torch.full((1,), t, dtype=torch.int64), cond)

        run("pytorch-eager", threads, t_encode, t_denoise)

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        enc = ort.InferenceSession(str(args.bundle / "encoder.onnx"), opts, providers=["CPUExecutionProvider"])
        den = ort.InferenceSession(str(args.bundle / "denoiser.onnx"), opts, providers=["CPUExecutionProvider"])

        def o_encode(feeds):
            outs = enc.run(None, feeds)
            return outs[0], (outs[1] if len(outs) > 1 else None)

        def o_denoise(x, t, cond):
            eps = den.run(["eps"], {"sample": x.numpy(), "timestep": np.full((1,), t, np.int64), "cond": cond})[0]
            return torch.from_numpy(eps)

        run("onnxruntime-python", threads, o_encode, o_denoise)

    results["floor"] = floor(policy, cfg, names)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


def floor(policy, cfg, names) -> dict:
    """Bytes and MACs of one control step (encoder once + 10 denoiser calls, batch 1), and this
    CPU's single-thread rates for them (GEMV bandwidth on a weight-sized matrix, GEMM FLOP/s)."""
    torch.set_num_threads(1)
    macs = {"encoder": 0, "denoiser": 0}
    part = {"name": "encoder"}

    def hook(mod, inp, out):
        x = inp[0]
        if isinstance(mod, torch.nn.Linear):
            macs[part["name"]] += x.numel() // x.shape[-1] * mod.in_features * mod.out_features
        elif isinstance(mod, (torch.nn.Conv1d, torch.nn.ConvTranspose1d)):
            w = mod.weight
            length = out.shape[-1] if isinstance(mod, torch.nn.Conv1d) else x.shape[-1]
            macs[part["name"]] += out.shape[0] * length * w.numel()

    hs = [m.register_forward_hook(hook) for m in policy.modules() if isinstance(m, (torch.nn.Linear, torch.nn.Conv1d, torch.nn.ConvTranspose1d))]
    feeds = {"points": torch.zeros(1, cfg.n_obs, cfg.n_points, 3), "proprio": torch.zeros(1, cfg.n_obs, cfg.proprio_dim),
             "task_emb": torch.zeros(1, cfg.text_dim), "subgoal_emb": torch.zeros(1, cfg.text_dim), "subgoal_pos": torch.zeros(1, dtype=torch.int64)}
    with torch.no_grad():
        cond, _ = policy.encoder(*[feeds[n] for n in names])
        part["name"] = "denoiser"
        policy.denoiser(torch.zeros(1, cfg.horizon, cfg.action_dim), torch.zeros(1, dtype=torch.int64), cond)
    for h in hs:
        h.remove()
    enc_bytes = sum(p.numel() * 4 for p in policy.encoder.parameters())
    den_bytes = sum(p.numel() * 4 for p in policy.denoiser.parameters())
    step_bytes = enc_bytes + 10 * den_bytes
    step_flops = 2 * (macs["encoder"] + 10 * macs["denoiser"])
    # GEMV over a weight-sized matrix: the rate at which batch-1 inference can stream its weights.
    k = 1024
    w = torch.randn(den_bytes // 4 // k, k)
    v = torch.randn(k)
    for _ in range(5):
        torch.mv(w, v)
    t0 = time.perf_counter()
    reps = 50
    for _ in range(reps):
        torch.mv(w, v)
    bw = w.numel() * 4 * reps / (time.perf_counter() - t0)
    a = torch.randn(1024, 1024)
    for _ in range(3):
        a @ a
    t0 = time.perf_counter()
    for _ in range(10):
        a @ a
    peak = 2 * 1024**3 * 10 / (time.perf_counter() - t0)
    out = {"encoder_weight_bytes": enc_bytes, "denoiser_weight_bytes": den_bytes, "encoder_macs": macs["encoder"],
           "denoiser_macs": macs["denoiser"], "step_weight_bytes": step_bytes, "step_flops": step_flops,
           "gemv_bytes_per_s_1thread": bw, "gemm_flops_per_s_1thread": peak,
           "floor_ms_bytes": step_bytes / bw * 1e3, "floor_ms_flops": step_flops / peak * 1e3}
    out["floor_ms"] = max(out["floor_ms_bytes"], out["floor_ms_flops"])
    print(f"floor (1 thread): weights read per step {step_bytes / 1e6:.1f} MB at {bw / 1e9:.1f} GB/s (GEMV) = {out['floor_ms_bytes']:.3f} ms; "
          f"{step_flops / 1e6:.1f} MFLOP at {peak / 1e9:.1f} GFLOP/s (GEMM) = {out['floor_ms_flops']:.3f} ms; floor {out['floor_ms']:.3f} ms", flush=True)
    return out


if __name__ == "__main__":
    main()
