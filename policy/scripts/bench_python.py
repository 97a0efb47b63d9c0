"""The control step of a bundle in PyTorch eager and in onnxruntime-Python, on the bundle's own
weights (weights.safetensors, the float16 EMA weights its graphs were exported from), plus the
floor that the model's bytes and FLOPs give on this CPU. Prints `name=value` lines (times in ms).

Step = FPS of the new observation's cloud (the older one is cached, as in the Rust runtime) +
normalise + encoder + 10 DDIM denoiser calls + un-normalise + the switch test. PyTorch eager runs
the network as trained (`denoiser(x, t, cond)`, FiLM not hoisted); onnxruntime-Python runs the
bundle's graphs the way the Rust runtime does (format 3: the FiLM table once, `film_cond` per
step; formats 1-2: `(sample, timestep, cond)` per call).

    .venv/bin/python policy/scripts/bench_python.py --bundle DIR [--threads 1] [--steps 300]

`policy/scripts/bench_policy.py` runs this next to the Rust bench, on the same weights.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "train"))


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


def summary(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)), "n": len(a)}


def load(bundle: Path):
    from sadp_train.export import policy_from_bundle

    policy, pj = policy_from_bundle(bundle)
    return policy, pj


def bench_python(bundle: Path, threads: int = 1, steps: int = 300, points: int = 1024) -> dict:
    """PyTorch eager and onnxruntime-Python steps on the bundle's weights; returns their figures."""
    import onnxruntime as ort

    from sadp_train.scheduler import DDIM

    policy, pj = load(bundle)
    cfg = policy.cfg
    nz = pj["normaliser"]
    lo = {k: np.asarray(nz[k]["min"], np.float32) for k in ("points", "proprio", "action")}
    hi = {k: np.asarray(nz[k]["max"], np.float32) for k in ("points", "proprio", "action")}
    norm = lambda x, k: (2.0 * (x - lo[k]) / (hi[k] - lo[k]) - 1.0).astype(np.float32)  # noqa: E731
    ddim = DDIM()
    pool = clouds(16, points)
    proprio = np.zeros((1, 2, cfg.proprio_dim), np.float32)
    emb = np.random.default_rng(1).normal(0, 0.05, (1, cfg.text_dim)).astype(np.float32)
    names = ["points", "proprio", "task_emb"] + {"text": ["subgoal_emb"], "index": ["subgoal_pos"], "none": []}[cfg.subgoal_input]
    results = {}

    def run(name: str, encode, denoise) -> None:
        cache: dict[int, np.ndarray] = {}
        noise_gen = torch.Generator().manual_seed(0)
        times, model = [], []
        for step in range(steps + 20):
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
            for i, t in enumerate(ddim.timesteps):
                x = ddim.step(denoise(x, i, t, cond), t, x)
            action = (x.numpy() + 1.0) / 2.0 * (hi["action"] - lo["action"]) + lo["action"]
            _switch = cont is not None and float(np.asarray(cont).reshape(-1)[0]) < pj["tau"]
            assert np.isfinite(action).all()
            t2 = time.perf_counter()
            if step >= 20:
                times.append((t2 - t0) * 1e3)
                model.append((t2 - t1) * 1e3)
        results[name] = {**summary(times), "model": summary(model)}

    torch.set_num_threads(threads)

    def t_encode(feeds):
        with torch.no_grad():
            cond, logit = policy.encoder(*[torch.from_numpy(feeds[n]) for n in names])
        return cond, (torch.sigmoid(logit).numpy() if logit is not None else None)

    def t_denoise(x, _i, t, cond):
        with torch.no_grad():
            return policy.denoiser(x, torch.full((1,), t, dtype=torch.int64), cond)

    run("pytorch_eager", t_encode, t_denoise)

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    session = lambda f: ort.InferenceSession(str(bundle / f), opts, providers=["CPUExecutionProvider"])  # noqa: E731
    enc = session("encoder.onnx")
    den = session("denoiser.onnx")
    enc_out = [o.name for o in enc.get_outputs()]
    hoisted = pj["format_version"] >= 3
    table = session("film_step.onnx").run(["film_step"], {"timestep": np.asarray(ddim.timesteps, np.int64)})[0] if hoisted else None

    def o_encode(feeds):
        outs = dict(zip(enc_out, enc.run(enc_out, feeds)))
        return outs, outs.get("continuation")

    def o_denoise(x, i, t, outs):
        if hoisted:
            feeds = {"sample": x.numpy(), "film": table[i][None] + outs["film_cond"]}
        else:
            feeds = {"sample": x.numpy(), "timestep": np.full((1,), t, np.int64), "cond": outs["cond"]}
        return torch.from_numpy(den.run(["eps"], feeds)[0])

    run("onnxruntime_python", o_encode, o_denoise)
    results["floor"] = floor(policy, cfg, names, hoisted)
    return results


def floor(policy, cfg, names, hoisted: bool) -> dict:
    """Bytes and MACs of one control step (encoder once + 10 denoiser calls, batch 1; with FiLM
    hoisted the FiLM projection of cond is part of the encoder and the timestep table is built
    at load), and this CPU's single-thread rates for them (GEMV bandwidth on a matrix the size
    of one denoiser call's weights, 1024² GEMM FLOP/s)."""
    torch.set_num_threads(1)
    den = policy.denoiser
    macs = {"encoder": 0, "denoiser": 0}
    part = {"name": "encoder"}
    counted: dict[str, set] = {"encoder": set(), "denoiser": set()}

    def hook(mod, inp, out):
        x = inp[0]
        counted[part["name"]].add(mod)
        if isinstance(mod, torch.nn.Linear):
            macs[part["name"]] += x.numel() // x.shape[-1] * mod.in_features * mod.out_features
        elif isinstance(mod, (torch.nn.Conv1d, torch.nn.ConvTranspose1d)):
            w = mod.weight
            length = out.shape[-1] if isinstance(mod, torch.nn.Conv1d) else x.shape[-1]
            macs[part["name"]] += out.shape[0] * length * w.numel()

    kinds = (torch.nn.Linear, torch.nn.Conv1d, torch.nn.ConvTranspose1d)
    hs = [m.register_forward_hook(hook) for m in policy.modules() if isinstance(m, kinds)]
    feeds = {"points": torch.zeros(1, cfg.n_obs, cfg.n_points, 3), "proprio": torch.zeros(1, cfg.n_obs, cfg.proprio_dim),
             "task_emb": torch.zeros(1, cfg.text_dim), "subgoal_emb": torch.zeros(1, cfg.text_dim), "subgoal_pos": torch.zeros(1, dtype=torch.int64)}
    x = torch.zeros(1, cfg.horizon, cfg.action_dim)
    with torch.no_grad():
        cond, _ = policy.encoder(*[feeds[n] for n in names])
        part["name"] = "denoiser"
        if hoisted:
            den.forward_film(x, torch.zeros(1, den.film_dim))
        else:
            den(x, torch.zeros(1, dtype=torch.int64), cond)
    for h in hs:
        h.remove()
    params = lambda mods: sum(p.numel() for m in mods for p in m.parameters(recurse=False))  # noqa: E731
    enc_bytes = 4 * params(counted["encoder"])
    den_bytes = 4 * params(counted["denoiser"])
    if hoisted:
        _, _, w_c = den.film_parts()
        enc_bytes += 4 * w_c.numel()
        macs["encoder"] += w_c.numel()
    step_bytes = enc_bytes + 10 * den_bytes
    step_flops = 2 * (macs["encoder"] + 10 * macs["denoiser"])
    # GEMV over a matrix the size of one denoiser call's weights: the rate at which batch-1
    # inference can stream them (from cache when they fit, as they do here).
    k = 256
    w = torch.randn(max(1, den_bytes // 4 // k), k)
    v = torch.randn(k)
    for _ in range(20):
        torch.mv(w, v)
    reps = 500
    t0 = time.perf_counter()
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
           "gemv_bytes_per_s": bw, "gemm_flops_per_s": peak,
           "bytes_ms": step_bytes / bw * 1e3, "flops_ms": step_flops / peak * 1e3}
    out["ms"] = max(out["bytes_ms"], out["flops_ms"])
    return out


def flatten(prefix: str, d: dict) -> list[tuple[str, object]]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += flatten(f"{prefix}{k}_", v)
        else:
            out.append((f"{prefix}{k}", v))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", type=Path, required=True)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--points", type=int, default=1024, help="raw points per observation before FPS")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    results = bench_python(args.bundle, args.threads, args.steps, args.points)
    for k, v in flatten("", results):
        print(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
