"""Write a policy bundle (DESIGN.md §4.6): encoder.onnx, denoiser.onnx, policy.json, the
parity fixtures (parity.safetensors + parity.json) the Rust runtime reproduces, and the EMA
weights in float16 (weights.safetensors, for `sadp-train fit --init BUNDLE`).

Format 2 (policy.json `format_version` 2) adds the `action_space` block (actions.py): what the
network's chunk means (relative increments or absolute poses) and the step limits the runtime
clamps row 0 to; the fixtures add `composed`, the absolute poses after composition and clamp.

Graphs take NORMALISED inputs (points xyz and proprio min–max scaled to [-1, 1]); the denoiser
works in normalised action space; text embeddings enter raw. Every graph is run in onnxruntime and
compared with PyTorch before anything is written to the bundle folder.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from sadp_train import __version__
from sadp_train.actions import TCP, action_names, compose
from sadp_train.errors import ExportError
from sadp_train.model import ModelConfig, SADPPolicy, n_parameters
from sadp_train.normalizer import MinMax
from sadp_train.scheduler import DDIM

FORMAT_VERSION = 2
WEIGHTS = "weights.safetensors"
TAU = 0.2
OPSET = 17
# Tolerances the Rust runtime must meet on the fixtures (un-normalised action units: metres,
# quaternion components, gripper command).
PARITY_TOLERANCE = {"action": {"atol": 2e-4, "rtol": 1e-4}, "continuation": {"atol": 1e-5}, "cond": {"atol": 1e-4}}
GRAPH_ATOL = 1e-4
PROPRIO_NAMES = [f"joint_pos_{i}" for i in range(6)] + [f"joint_vel_{i}" for i in range(6)] + ["tcp_x", "tcp_y", "tcp_z", "tcp_qx", "tcp_qy", "tcp_qz", "tcp_qw", "gripper"]
ACTION_NAMES = action_names("absolute")


def save_weights(policy: nn.Module, path: Path) -> int:
    """The weights as float16 safetensors (a tensor beyond float16's range stays float32); bytes."""
    from safetensors.torch import save_file

    out = {}
    for k, v in policy.state_dict().items():
        v = v.detach().cpu().contiguous()
        if v.is_floating_point():
            v = v.to(torch.float16) if float(v.abs().max()) < 6.0e4 else v.float()
        out[k] = v.contiguous()
    save_file(out, str(path), metadata={"format": "sadp-weights", "dtype": "float16"})
    return path.stat().st_size


class EncoderGraph(nn.Module):
    """The observation encoder with the sigmoid head, as exported."""

    def __init__(self, policy: SADPPolicy) -> None:
        super().__init__()
        self.enc = policy.encoder

    def forward(self, points, proprio, task_emb, subgoal=None):
        cond, logit = self.enc(points, proprio, task_emb, subgoal)
        return cond if logit is None else (cond, torch.sigmoid(logit))


def encoder_io(cfg: ModelConfig) -> tuple[list[str], list[str]]:
    inputs = ["points", "proprio", "task_emb"] + {"text": ["subgoal_emb"], "index": ["subgoal_pos"], "none": []}[cfg.subgoal_input]
    outputs = ["cond", "continuation"] if cfg.has_head else ["cond"]
    return inputs, outputs


def git_revision() -> str:
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here, capture_output=True, text=True, timeout=10).stdout.strip()
        return (rev + ("-dirty" if dirty else "")) if rev else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _normalised_inputs(raw: dict, norm: dict[str, MinMax], cfg: ModelConfig) -> dict[str, np.ndarray]:
    feeds = {
        "points": norm["points"].normalise(raw["points"]),
        "proprio": norm["proprio"].normalise(raw["proprio"]),
        "task_emb": raw["task_emb"].astype(np.float32),
    }
    if cfg.subgoal_input == "text":
        feeds["subgoal_emb"] = raw["subgoal_emb"].astype(np.float32)
    elif cfg.subgoal_input == "index":
        feeds["subgoal_pos"] = raw["subgoal_pos"].astype(np.int64)
    return feeds


def _torch_encode(policy: SADPPolicy, feeds: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
    names, _ = encoder_io(policy.cfg)
    args = [torch.from_numpy(feeds[n]) for n in names]
    with torch.no_grad():
        cond, logit = policy.encoder(*args)
    return cond, (torch.sigmoid(logit) if logit is not None else None)


def _export_graphs(policy: SADPPolicy, folder: Path, example: dict) -> None:
    cfg = policy.cfg
    names, outs = encoder_io(cfg)
    args = tuple(torch.from_numpy(example[n]) for n in names)
    dyn = {n: {0: "batch"} for n in names + outs}
    with torch.no_grad(), warnings.catch_warnings():
        # The legacy (TorchScript) exporter is used on purpose: it needs no onnxscript and gives
        # compact, constant-folded graphs. Its deprecation and tracer notes are expected here.
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(EncoderGraph(policy).eval(), args, str(folder / "encoder.onnx"), dynamo=False, opset_version=OPSET,
                          do_constant_folding=True, input_names=names, output_names=outs, dynamic_axes=dyn)
        cond, _ = _torch_encode(policy, example)
        b = cond.shape[0]
        sample = torch.zeros(b, cfg.horizon, cfg.action_dim)
        ts = torch.full((b,), 90, dtype=torch.int64)
        torch.onnx.export(policy.denoiser.eval(), (sample, ts, cond), str(folder / "denoiser.onnx"), dynamo=False, opset_version=OPSET,
                          do_constant_folding=True, input_names=["sample", "timestep", "cond"], output_names=["eps"],
                          dynamic_axes={"sample": {0: "batch"}, "timestep": {0: "batch"}, "cond": {0: "batch"}, "eps": {0: "batch"}})


def _sessions(folder: Path):
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    return (ort.InferenceSession(str(folder / "encoder.onnx"), opts, providers=["CPUExecutionProvider"]),
            ort.InferenceSession(str(folder / "denoiser.onnx"), opts, providers=["CPUExecutionProvider"]))


def run_pipeline_ort(enc, den, feeds: dict, noise: np.ndarray, ddim: DDIM) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The runtime's control step in onnxruntime: encoder, then 10 DDIM steps (normalised)."""
    outs = enc.run(None, feeds)
    cond = outs[0]
    cont = outs[1] if len(outs) > 1 else None
    x = torch.from_numpy(noise.copy())
    for t in ddim.timesteps:
        eps = den.run(["eps"], {"sample": x.numpy(), "timestep": np.full((x.shape[0],), t, dtype=np.int64), "cond": cond})[0]
        x = ddim.step(torch.from_numpy(eps), t, x)
    return x.numpy(), cond, cont


def run_pipeline_torch(policy: SADPPolicy, feeds: dict, noise: np.ndarray, ddim: DDIM):
    cond, cont = _torch_encode(policy, feeds)
    with torch.no_grad():
        x = ddim.sample(policy.denoiser, torch.from_numpy(noise), cond)
    return x.numpy(), cond.numpy(), (cont.numpy() if cont is not None else None)


def _parity_rows(data, n: int = 4) -> np.ndarray:
    """A few frames spread over the set, including a segment boundary (label 0) when there is one."""
    total = len(data)
    rows = list(np.linspace(0, total - 1, num=min(n, total)).round().astype(int))
    zeros = np.nonzero(data.raw["continuation"] == 0)[0]
    if len(zeros) and not any(data.raw["continuation"][r] == 0 for r in rows):
        rows[-1] = int(zeros[len(zeros) // 2])
    return np.asarray(rows, dtype=np.int64)


def bundle_tau(gate: dict | None) -> tuple[float, str]:
    """The switching threshold the bundle ships with, and why: the tau that maximises the switch
    F1 on the held-out demonstrations of the final gate (never the evaluation scenes), else the
    paper's 0.2. The focal-loss head is not calibrated: on the CPU recipe p_t sits near 0.5 at
    boundaries and above it elsewhere, so a fixed 0.2 would never switch."""
    if gate and gate.get("boundaries", 0) > 0 and gate.get("best_f1_switch", 0.0) > 0.0 and gate.get("best_tau") is not None:
        tau = round(float(gate["best_tau"]), 3)
        return tau, (f"{tau}: best switch F1 ({gate['best_f1_switch']:.2f}) on {gate.get('frames', '?')} frames of held-out "
                     f"demonstrations at the final gate; at the paper's {TAU} the F1 there was {gate.get('f1_switch', 0.0):.2f}")
    return TAU, f"{TAU}: the paper's value (no held-out gate with boundaries)"


def write_bundle(policy: SADPPolicy, data, out: Path, provenance: dict, seed: int = 0) -> Path:
    """Export, verify and write the bundle for `policy` (use the EMA weights) trained on `data`."""
    from safetensors.numpy import save_file

    policy = policy.cpu().eval()
    cfg = policy.cfg
    norm = data.normaliser
    tau, tau_choice = bundle_tau(provenance.get("gate"))
    ddim = DDIM()
    rows = _parity_rows(data)
    raw = data.raw_batch(rows)
    feeds = _normalised_inputs(raw, norm, cfg)
    gen = torch.Generator().manual_seed(seed + 12345)
    noise = torch.randn((len(rows), cfg.horizon, cfg.action_dim), generator=gen).numpy()

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".bundle-", dir=out.parent))
    try:
        _export_graphs(policy, tmp, feeds)
        enc, den = _sessions(tmp)
        # 1. Each graph against PyTorch, at the runtime's batch 1 and at the fixture batch.
        worst = {"cond": 0.0, "continuation": 0.0, "eps": 0.0}
        for sl in (slice(0, 1), slice(None)):
            f = {k: v[sl] for k, v in feeds.items()}
            cond_t, cont_t = _torch_encode(policy, f)
            got = enc.run(None, f)
            worst["cond"] = max(worst["cond"], float(np.abs(got[0] - cond_t.numpy()).max()))
            if cont_t is not None:
                worst["continuation"] = max(worst["continuation"], float(np.abs(got[1] - cont_t.numpy()).max()))
            for t in (90, 40, 0):
                ts = np.full((cond_t.shape[0],), t, dtype=np.int64)
                x = noise[sl]
                with torch.no_grad():
                    eps_t = policy.denoiser(torch.from_numpy(x), torch.from_numpy(ts), cond_t).numpy()
                eps_o = den.run(["eps"], {"sample": x, "timestep": ts, "cond": cond_t.numpy()})[0]
                worst["eps"] = max(worst["eps"], float(np.abs(eps_o - eps_t).max()))
        if max(worst.values()) > GRAPH_ATOL:
            raise ExportError(f"onnxruntime disagrees with PyTorch: max abs differences {worst} > {GRAPH_ATOL}")
        # 2. The whole control step (references for the Rust parity test).
        act_n, cond_ref, cont_ref = run_pipeline_torch(policy, feeds, noise, ddim)
        act_o, _, cont_o = run_pipeline_ort(enc, den, feeds, noise, ddim)
        action_ref = norm["action"].unnormalise(act_n).astype(np.float32)
        action_ort = norm["action"].unnormalise(act_o).astype(np.float32)
        diff_action = float(np.abs(action_ref - action_ort).max())
        if not np.allclose(action_ort, action_ref, atol=PARITY_TOLERANCE["action"]["atol"], rtol=PARITY_TOLERANCE["action"]["rtol"]):
            raise ExportError(f"onnxruntime control step disagrees with PyTorch: action max abs difference {diff_action}")
        if not np.isfinite(action_ref).all():
            raise ExportError("the exported policy produces non-finite actions")
        fixtures = {
            "points": raw["points"].astype(np.float32),
            "proprio": raw["proprio"].astype(np.float32),
            "task_emb": raw["task_emb"].astype(np.float32),
            "subgoal_emb": raw["subgoal_emb"].astype(np.float32),
            "subgoal_pos": raw["subgoal_pos"].astype(np.int64),
            "noise": noise.astype(np.float32),
            "action": action_ref,
            "action_normalised": act_n.astype(np.float32),
            "cond": cond_ref.astype(np.float32),
        }
        space = data.action_space
        fixtures["composed"] = compose(action_ref.astype(np.float64), raw["proprio"][:, -1, TCP].astype(np.float64), space).astype(np.float32)
        if cont_ref is not None:
            fixtures["continuation"] = cont_ref.astype(np.float32)
        save_file({k: np.ascontiguousarray(v) for k, v in fixtures.items()}, str(tmp / "parity.safetensors"))
        enc_in, enc_out = encoder_io(cfg)
        parity = {
            "format_version": FORMAT_VERSION,
            "cases": int(len(rows)),
            "dataset_rows": rows.tolist(),
            "source_rows": [int(data.raw["source_row"][r]) for r in rows],
            "tensors": {k: {"shape": list(v.shape), "dtype": str(v.dtype)} for k, v in fixtures.items()},
            "inputs_raw": True,
            "encoder_inputs": enc_in,
            "tolerance": PARITY_TOLERANCE,
            "onnxruntime_python_max_abs_diff": {**worst, "action": diff_action,
                                                "continuation_step": float(np.abs(cont_o - cont_ref).max()) if cont_ref is not None else None},
            "procedure": "normalise points/proprio with policy.json normaliser; encoder.onnx -> cond, continuation; "
                         "x = noise; for t in scheduler.timesteps: x = ddim_step(denoiser(x, t, cond), t, x); action = unnormalise(x); "
                         "composed = compose(action, observed TCP = proprio[:, -1, 12:19], policy.json action_space) (row-0 clamp, chained)",
        }
        (tmp / "parity.json").write_text(json.dumps(parity, indent=1))
        policy_json = {
            "format_version": FORMAT_VERSION,
            "variant": cfg.variant,
            "has_continuation_head": cfg.has_head,
            "subgoal_input": cfg.subgoal_input,
            "horizons": {"n_obs": cfg.n_obs, "horizon": cfg.horizon, "n_act": 1},
            "dims": {"points": cfg.n_points, "point_dim": 3, "proprio": cfg.proprio_dim, "action": cfg.action_dim, "text": cfg.text_dim,
                     "cond": cfg.cond_dim, "max_subgoals": cfg.max_subgoals},
            "proprio_names": PROPRIO_NAMES if cfg.proprio_dim == len(PROPRIO_NAMES) else None,
            "action_names": space["names"] if cfg.action_dim == len(space["names"]) else None,
            "action_space": space,
            "graphs": {"encoder": {"file": "encoder.onnx", "inputs": enc_in, "outputs": enc_out},
                       "denoiser": {"file": "denoiser.onnx", "inputs": ["sample", "timestep", "cond"], "outputs": ["eps"]},
                       "inputs_normalised": True, "opset": OPSET},
            "normaliser": {"kind": "minmax", "range": [-1.0, 1.0], "formula": "x_n = 2 (x - min) / (max - min) - 1",
                           "points": norm["points"].to_json(), "proprio": norm["proprio"].to_json(), "action": norm["action"].to_json()},
            "scheduler": ddim.to_json(),
            "tau": tau,
            "text_encoder": {"id": data.text_encoder.id, "dim": data.text_encoder.dim},
            "network": {**cfg.to_dict(), "parameters": n_parameters(policy)},
            "provenance": {**provenance, "tau_choice": tau_choice, "git_revision": git_revision(), "sadp_train_version": __version__,
                           "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")},
            "parity": {"fixtures": "parity.safetensors", "spec": "parity.json"},
            "weights": {"file": WEIGHTS, "dtype": "float16", "of": "EMA"},
        }
        weight_bytes = save_weights(policy, tmp / WEIGHTS)
        policy_json["network"]["bytes"] = {"encoder.onnx": (tmp / "encoder.onnx").stat().st_size,
                                           "denoiser.onnx": (tmp / "denoiser.onnx").stat().st_size, WEIGHTS: weight_bytes}
        (tmp / "policy.json").write_text(json.dumps(policy_json, indent=1))
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except Exception:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def export_from_checkpoint(checkpoint: Path, out: Path) -> Path:
    """`sadp-train export CKPT --out DIR`: the bundle from a checkpoint's EMA weights."""
    from sadp_train.fit import data_from_state

    if not Path(checkpoint).is_file():
        raise ExportError(f"{checkpoint}: checkpoint not found")
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    cfg = ModelConfig(**state["model_cfg"])
    policy = SADPPolicy(cfg)
    policy.load_state_dict(state["ema"]["model"])
    data = data_from_state(state, checkpoint)
    tc = state["train_cfg"]
    prov = {"dataset": state["dataset"], "dataset_manifest_sha256": state["manifest_sha256"], "epochs": tc["epochs"], "steps": state["step"],
            "seed": tc["seed"], "batch_size": tc["batch_size"], "lr": tc["lr"], "lambda_max": tc["lambda_max"], "bf16": tc["bf16"],
            "world_size": state.get("world_size", 1), "actions": tc.get("actions"), "noise_draws": tc.get("noise_draws"),
            "points": cfg.n_points, "init": tc.get("init"), "data_report": data.data_report,
            "gate": state["gates"][-1] if state.get("gates") else None}
    if "head_stage" in state:
        prov["head_stage"] = state["head_stage"]
        # The head changed after the fit's last gate: gate this policy again on the same frames.
        from sadp_train.gate import DEFAULT_TAU, Gate

        gate = Gate([(data, data.val_rows)], data.action_space, tau=tc.get("tau", DEFAULT_TAU)) if len(data.val_rows) else None
        if gate:
            prov["gate_fit"] = prov["gate"]
            prov["gate"] = {"step": state["step"], "after": "head_stage", **gate.evaluate(policy, data.normaliser)}
    return write_bundle(policy, data, out, prov, seed=tc["seed"])
