"""Write a policy bundle (DESIGN.md §4.6): encoder.onnx, film_step.onnx, denoiser.onnx,
policy.json, the parity fixtures (parity.safetensors + parity.json) the Rust runtime reproduces, and the EMA
weights in float16 (weights.safetensors, for `sadp-train fit --init BUNDLE`).

Format 2 (policy.json `format_version` 2) adds the `action_space` block (actions.py): what the
network's chunk means (relative increments or absolute poses) and the step limits the runtime
clamps row 0 to; the fixtures add `composed`, the absolute poses after composition and clamp.

Format 3 hoists the denoiser's FiLM (unet.py): `encoder.onnx` also outputs `film_cond` (the
condition's part of every block's FiLM, once per control step), `film_step.onnx` maps the
schedule's timesteps to their part (once at load), and `denoiser.onnx` takes (sample, film =
film_step[t] + film_cond). `graphs.denoiser.precision` records the denoiser's weights (fp32, or
int8 dynamic quantisation). `upgrade_bundle` turns a format-2 bundle into a format-3 one from its
weights.safetensors and the raw inputs of its fixtures.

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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from sadp_train import __version__
from sadp_train.actions import TCP, action_names, compose
from sadp_train.dense_unet import DenseUnet1D
from sadp_train.errors import ExportError
from sadp_train.model import ModelConfig, SADPPolicy, n_parameters
from sadp_train.normalizer import MinMax
from sadp_train.scheduler import DDIM

FORMAT_VERSION = 3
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
    """The observation encoder with the sigmoid head and the condition's part of every FiLM, as
    exported: (cond, film_cond[, continuation])."""

    def __init__(self, policy: SADPPolicy) -> None:
        super().__init__()
        self.enc = policy.encoder
        self.den = policy.denoiser
        _, _, w_c = policy.denoiser.film_parts()
        self.register_buffer("w_c", w_c.detach().clone())

    def forward(self, points, proprio, task_emb, subgoal=None):
        cond, logit = self.enc(points, proprio, task_emb, subgoal)
        film_cond = self.den.film_cond(cond, (None, None, self.w_c))
        return (cond, film_cond) if logit is None else (cond, film_cond, torch.sigmoid(logit))


class FilmStepGraph(nn.Module):
    """timestep [T] -> film_step [T, F]: the timestep's part of every FiLM (run once at load)."""

    def __init__(self, policy: SADPPolicy) -> None:
        super().__init__()
        self.den = policy.denoiser
        w_t, b, _ = policy.denoiser.film_parts()
        self.register_buffer("w_t", w_t.detach().clone())
        self.register_buffer("b", b.detach().clone())

    def forward(self, timestep):
        return self.den.film_step(timestep, (self.w_t, self.b, None))


class DenoiserGraph(nn.Module):
    """(sample [B,H,A], film [B,F]) -> eps [B,H,A], film = film_step[t] + film_cond: the U-Net's
    `forward_film` with every convolution a Gemm over the fixed horizon (dense_unet.py: 152
    ONNX Runtime nodes per call instead of 220 for the per-task network)."""

    def __init__(self, policy: SADPPolicy) -> None:
        super().__init__()
        self.den = DenseUnet1D(policy.denoiser, policy.cfg.horizon)

    def forward(self, sample, film):
        return self.den(sample, film)


def encoder_io(cfg: ModelConfig) -> tuple[list[str], list[str]]:
    inputs = ["points", "proprio", "task_emb"] + {"text": ["subgoal_emb"], "index": ["subgoal_pos"], "none": []}[cfg.subgoal_input]
    outputs = ["cond", "film_cond"] + (["continuation"] if cfg.has_head else [])
    return inputs, outputs


GRAPHS = {
    "film_step": {"file": "film_step.onnx", "inputs": ["timestep"], "outputs": ["film_step"]},
    "denoiser": {"file": "denoiser.onnx", "inputs": ["sample", "film"], "outputs": ["eps"]},
}
PRECISIONS = ("fp32", "int8")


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
    common = {"dynamo": False, "opset_version": OPSET, "do_constant_folding": True}
    with torch.no_grad(), warnings.catch_warnings():
        # The legacy (TorchScript) exporter is used on purpose: it needs no onnxscript and gives
        # compact, constant-folded graphs. Its deprecation and tracer notes are expected here.
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(EncoderGraph(policy).eval(), args, str(folder / "encoder.onnx"), input_names=names, output_names=outs,
                          dynamic_axes=dyn, **common)
        ts = torch.full((2,), 90, dtype=torch.int64)
        torch.onnx.export(FilmStepGraph(policy).eval(), (ts,), str(folder / GRAPHS["film_step"]["file"]), input_names=["timestep"],
                          output_names=["film_step"], dynamic_axes={"timestep": {0: "steps"}, "film_step": {0: "steps"}}, **common)
        b = args[0].shape[0]
        sample = torch.zeros(b, cfg.horizon, cfg.action_dim)
        film = torch.zeros(b, policy.denoiser.film_dim)
        torch.onnx.export(DenoiserGraph(policy).eval(), (sample, film), str(folder / GRAPHS["denoiser"]["file"]), input_names=["sample", "film"],
                          output_names=["eps"], dynamic_axes={"sample": {0: "batch"}, "film": {0: "batch"}, "eps": {0: "batch"}}, **common)


def quantise_denoiser(folder: Path, precision: str) -> None:
    """Rewrites denoiser.onnx at `precision`: fp32 leaves it; int8 is onnxruntime's dynamic
    quantisation (int8 weights, activations quantised per call)."""
    if precision not in PRECISIONS:
        raise ExportError(f"denoiser precision {precision!r} is not one of {', '.join(PRECISIONS)}")
    if precision == "fp32":
        return
    from onnxruntime.quantization import QuantType, quantize_dynamic

    path = folder / GRAPHS["denoiser"]["file"]
    tmp = folder / "denoiser.int8.onnx"
    quantize_dynamic(str(path), str(tmp), weight_type=QuantType.QInt8)
    os.replace(tmp, path)


class Sessions:
    """The three graphs of a format-3 bundle in onnxruntime (1 thread, CPU)."""

    def __init__(self, folder: Path, threads: int = 1) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1

        def load(name):
            return ort.InferenceSession(str(folder / name), opts, providers=["CPUExecutionProvider"])

        self.enc = load("encoder.onnx")
        self.film = load(GRAPHS["film_step"]["file"])
        self.den = load(GRAPHS["denoiser"]["file"])
        self.enc_out = [o.name for o in self.enc.get_outputs()]

    def encode(self, feeds: dict) -> dict[str, np.ndarray]:
        return dict(zip(self.enc_out, self.enc.run(self.enc_out, feeds)))

    def film_steps(self, timesteps) -> np.ndarray:
        return self.film.run(["film_step"], {"timestep": np.asarray(timesteps, dtype=np.int64)})[0]

    def eps(self, sample: np.ndarray, film: np.ndarray) -> np.ndarray:
        return self.den.run(["eps"], {"sample": sample.astype(np.float32), "film": film.astype(np.float32)})[0]


def run_pipeline_ort(s: Sessions, feeds: dict, noise: np.ndarray, ddim: DDIM) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The runtime's control step in onnxruntime: the FiLM table once, the encoder, then 10 DDIM
    steps over the denoiser with film = film_step[t] + film_cond (normalised action space)."""
    table = s.film_steps(ddim.timesteps)
    outs = s.encode(feeds)
    x = torch.from_numpy(noise.copy())
    for i, t in enumerate(ddim.timesteps):
        eps = s.eps(x.numpy(), table[i][None, :] + outs["film_cond"])
        x = ddim.step(torch.from_numpy(eps), t, x)
    return x.numpy(), outs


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


# The paper's tau is kept when the held-out gate's switch F1 at it reaches this; below it (a head
# that does not fire at 0.2) the bundle ships the tau of the best held-out F1 instead.
TAU_KEEP_F1 = 0.5


def bundle_tau(gate: dict | None) -> tuple[float, str]:
    """The switching threshold the bundle ships with, and why. The paper's 0.2 when the head
    fires there on the held-out demonstrations of the final gate (switch F1 >= TAU_KEEP_F1): a
    higher tau picked by F1 on a few held-out episodes switches early in closed loop, and an
    early switch skips the rest of a subgoal (close_drawer after the head stage: tau 0.57 → 50 %
    success, 0.2 → see docs/RESULTS.md). Else (a head whose p_t stays near 0.5 at boundaries, as a
    short joint run without the head stage leaves it) the tau of the best held-out F1; never a
    tau chosen on the evaluation scenes."""
    if gate and gate.get("boundaries", 0) > 0 and gate.get("f1_switch") is not None and gate["f1_switch"] >= TAU_KEEP_F1:
        best = f"; the best F1 there, {gate['best_f1_switch']:.2f}, is at tau {gate['best_tau']:.3f}" if gate.get("best_tau") is not None else ""
        return TAU, (f"{TAU}: the paper's value; switch F1 {gate['f1_switch']:.2f} at it on {gate.get('frames', '?')} frames of held-out "
                     f"demonstrations at the final gate{best}")
    if gate and gate.get("boundaries", 0) > 0 and gate.get("best_f1_switch", 0.0) > 0.0 and gate.get("best_tau") is not None:
        tau = round(float(gate["best_tau"]), 3)
        return tau, (f"{tau}: best switch F1 ({gate['best_f1_switch']:.2f}) on {gate.get('frames', '?')} frames of held-out "
                     f"demonstrations at the final gate; at the paper's {TAU} the F1 there was {gate.get('f1_switch', 0.0):.2f}")
    return TAU, f"{TAU}: the paper's value (no held-out gate with boundaries)"


@dataclass
class BundleSpec:
    """Everything a bundle holds besides the network: the normaliser, the action space, the text
    encoder, tau, provenance, and the raw inputs (with their DDIM noise) of the parity cases."""

    normaliser: dict[str, MinMax]
    action_space: dict
    text_encoder: dict
    tau: float
    tau_choice: str
    provenance: dict
    raw: dict[str, np.ndarray]
    noise: np.ndarray
    rows: dict = field(default_factory=dict)
    observes: dict | None = None


def write_bundle(policy: SADPPolicy, data, out: Path, provenance: dict, seed: int = 0, precision: str = "fp32") -> Path:
    """Export, verify and write the bundle for `policy` (use the EMA weights) trained on `data`."""
    cfg = policy.cfg
    tau, tau_choice = bundle_tau(provenance.get("gate"))
    rows = _parity_rows(data)
    raw = data.raw_batch(rows)
    gen = torch.Generator().manual_seed(seed + 12345)
    noise = torch.randn((len(rows), cfg.horizon, cfg.action_dim), generator=gen).numpy()
    spec = BundleSpec(normaliser=data.normaliser, action_space=data.action_space,
                      text_encoder={"id": data.text_encoder.id, "dim": data.text_encoder.dim}, tau=tau, tau_choice=tau_choice,
                      provenance=provenance, raw=raw, noise=noise,
                      rows={"dataset_rows": rows.tolist(), "source_rows": [int(data.raw["source_row"][r]) for r in rows]},
                      observes=data.observes)
    return write_bundle_spec(policy, spec, out, precision=precision)


OBSERVATION = {"proprio": "sadp-proprio-1", "gripper": "position"}


def write_bundle_spec(policy: SADPPolicy, spec: BundleSpec, out: Path, precision: str = "fp32") -> Path:
    """Export the three graphs, check each against PyTorch and the whole control step against
    the PyTorch reference, then write the bundle folder (atomically: a temp folder renamed)."""
    from safetensors.numpy import save_file

    policy = policy.cpu().eval()
    cfg = policy.cfg
    norm = spec.normaliser
    ddim = DDIM()
    raw, noise = spec.raw, spec.noise
    feeds = _normalised_inputs(raw, norm, cfg)

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".bundle-", dir=out.parent))
    try:
        _export_graphs(policy, tmp, feeds)
        quantise_denoiser(tmp, precision)
        s = Sessions(tmp)
        den = policy.denoiser
        # 1. Each graph against PyTorch, at the runtime's batch 1 and at the fixture batch.
        worst = {"cond": 0.0, "film_cond": 0.0, "film_step": 0.0, "continuation": 0.0, "eps": 0.0}
        with torch.no_grad():
            table_t = den.film_step(torch.as_tensor(ddim.timesteps, dtype=torch.int64)).numpy()
        table = s.film_steps(ddim.timesteps)
        worst["film_step"] = float(np.abs(table - table_t).max())
        for sl in (slice(0, 1), slice(None)):
            f = {k: v[sl] for k, v in feeds.items()}
            cond_t, cont_t = _torch_encode(policy, f)
            with torch.no_grad():
                film_cond_t = den.film_cond(cond_t).numpy()
            got = s.encode(f)
            worst["cond"] = max(worst["cond"], float(np.abs(got["cond"] - cond_t.numpy()).max()))
            worst["film_cond"] = max(worst["film_cond"], float(np.abs(got["film_cond"] - film_cond_t).max()))
            if cont_t is not None:
                worst["continuation"] = max(worst["continuation"], float(np.abs(got["continuation"] - cont_t.numpy()).max()))
            for t in (90, 40, 0):
                i = ddim.timesteps.index(t)
                ts = np.full((cond_t.shape[0],), t, dtype=np.int64)
                x = noise[sl]
                with torch.no_grad():
                    eps_t = den(torch.from_numpy(x), torch.from_numpy(ts), cond_t).numpy()
                eps_o = s.eps(x, table[i][None, :] + got["film_cond"])
                worst["eps"] = max(worst["eps"], float(np.abs(eps_o - eps_t).max()))
        graph_atol = GRAPH_ATOL if precision == "fp32" else None
        if graph_atol is not None and max(worst.values()) > graph_atol:
            raise ExportError(f"onnxruntime disagrees with PyTorch: max abs differences {worst} > {graph_atol}")
        # 2. The whole control step (references for the Rust parity test).
        act_n, cond_ref, cont_ref = run_pipeline_torch(policy, feeds, noise, ddim)
        act_o, outs_o = run_pipeline_ort(s, feeds, noise, ddim)
        action_ref = norm["action"].unnormalise(act_n).astype(np.float32)
        action_ort = norm["action"].unnormalise(act_o).astype(np.float32)
        diff_action = float(np.abs(action_ref - action_ort).max())
        tol = PARITY_TOLERANCE["action"]
        if not np.allclose(action_ort, action_ref, atol=tol["atol"], rtol=tol["rtol"]):
            raise ExportError(f"onnxruntime control step ({precision} denoiser) disagrees with PyTorch: action max abs difference "
                              f"{diff_action:.3g} > {tol['atol']} + {tol['rtol']} |ref|")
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
            "film_cond": outs_o["film_cond"].astype(np.float32),
            "film_step": table_t.astype(np.float32),
        }
        space = spec.action_space
        fixtures["composed"] = compose(action_ref.astype(np.float64), raw["proprio"][:, -1, TCP].astype(np.float64), space).astype(np.float32)
        if cont_ref is not None:
            fixtures["continuation"] = cont_ref.astype(np.float32)
        save_file({k: np.ascontiguousarray(v) for k, v in fixtures.items()}, str(tmp / "parity.safetensors"))
        enc_in, enc_out = encoder_io(cfg)
        parity = {
            "format_version": FORMAT_VERSION,
            "cases": int(len(noise)),
            **spec.rows,
            "tensors": {k: {"shape": list(v.shape), "dtype": str(v.dtype)} for k, v in fixtures.items()},
            "inputs_raw": True,
            "encoder_inputs": enc_in,
            "tolerance": PARITY_TOLERANCE,
            "denoiser_precision": precision,
            "onnxruntime_python_max_abs_diff": {**worst, "action": diff_action,
                                                "continuation_step": float(np.abs(outs_o["continuation"] - cont_ref).max()) if cont_ref is not None else None},
            "procedure": "normalise points/proprio with policy.json normaliser; film_step.onnx(scheduler.timesteps) -> film_step [T, F] (once); "
                         "encoder.onnx -> cond, film_cond, continuation; x = noise; for i, t in enumerate(scheduler.timesteps): "
                         "x = ddim_step(denoiser(x, film_step[i] + film_cond), t, x); action = unnormalise(x); "
                         "composed = compose(action, observed TCP = proprio[:, -1, 12:19], policy.json action_space) (row-0 clamp, chained). "
                         "References (action, cond, film_step, continuation) are the PyTorch model's; film_cond is onnxruntime's.",
        }
        (tmp / "parity.json").write_text(json.dumps(parity, indent=1))
        policy_json = {
            "format_version": FORMAT_VERSION,
            "variant": cfg.variant,
            "has_continuation_head": cfg.has_head,
            "subgoal_input": cfg.subgoal_input,
            "horizons": {"n_obs": cfg.n_obs, "horizon": cfg.horizon, "n_act": 1},
            "dims": {"points": cfg.n_points, "point_dim": 3, "proprio": cfg.proprio_dim, "action": cfg.action_dim, "text": cfg.text_dim,
                     "cond": cfg.cond_dim, "film": den.film_dim, "max_subgoals": cfg.max_subgoals},
            "proprio_names": PROPRIO_NAMES if cfg.proprio_dim == len(PROPRIO_NAMES) else None,
            "action_names": space["names"] if cfg.action_dim == len(space["names"]) else None,
            "action_space": space,
            "graphs": {"encoder": {"file": "encoder.onnx", "inputs": enc_in, "outputs": enc_out},
                       "film_step": GRAPHS["film_step"],
                       "denoiser": {**GRAPHS["denoiser"], "precision": precision},
                       "inputs_normalised": True, "opset": OPSET},
            "normaliser": {"kind": "minmax", "range": [-1.0, 1.0], "formula": "x_n = 2 (x - min) / (max - min) - 1",
                           "points": norm["points"].to_json(), "proprio": norm["proprio"].to_json(), "action": norm["action"].to_json()},
            "scheduler": ddim.to_json(),
            "tau": spec.tau,
            "text_encoder": dict(spec.text_encoder),
            "network": {**cfg.to_dict(), "parameters": n_parameters(policy)},
            "provenance": {**spec.provenance, "tau_choice": spec.tau_choice, "git_revision": git_revision(), "sadp_train_version": __version__,
                           "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")},
            "parity": {"fixtures": "parity.safetensors", "spec": "parity.json"},
            "weights": {"file": WEIGHTS, "dtype": "float16", "of": "EMA"},
        }
        if spec.observes:
            policy_json["observes"] = spec.observes
        # The observation contract of the data (docs/FORMATS.md): every backend builds proprio
        # with sadp_robot::ProprioBuilder; generated and simulator data carry the fingers'
        # measured opening (a Robotiq gripper through sadp-ursim reports the same).
        policy_json["observation"] = dict(OBSERVATION)
        weight_bytes = save_weights(policy, tmp / WEIGHTS)
        graph_files = ["encoder.onnx", GRAPHS["film_step"]["file"], GRAPHS["denoiser"]["file"]]
        policy_json["network"]["bytes"] = {**{g: (tmp / g).stat().st_size for g in graph_files}, WEIGHTS: weight_bytes}
        (tmp / "policy.json").write_text(json.dumps(policy_json, indent=1))
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except Exception:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def export_from_checkpoint(checkpoint: Path, out: Path, precision: str = "fp32") -> Path:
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
            fit_rows = [g for g in state.get("gates", []) if g.get("after") is None]
            prov["gate_fit"] = fit_rows[-1] if fit_rows else prov["gate"]
            prov["gate"] = {"step": state["step"], "after": "head_stage", **gate.evaluate(policy, data.normaliser)}
    return write_bundle(policy, data, out, prov, seed=tc["seed"], precision=precision)


def policy_from_bundle(folder: Path) -> tuple[SADPPolicy, dict]:
    """The network of a bundle (format 2 or 3) from its policy.json `network` block and its
    weights.safetensors (float16 EMA weights, loaded as float32), in eval mode; and policy.json."""
    from safetensors.torch import load_file as load_torch

    folder = Path(folder)
    pj_path = folder / "policy.json"
    if not pj_path.is_file():
        raise ExportError(f"{pj_path}: missing (not a policy bundle)")
    pj = json.loads(pj_path.read_text())
    weights = folder / pj.get("weights", {}).get("file", WEIGHTS)
    if not weights.is_file() or "network" not in pj:
        raise ExportError(f"{weights}: missing (a format {pj.get('format_version')} bundle without weights cannot be rebuilt; "
                          "re-export it from its checkpoint with `sadp-train export`)")
    fields = set(ModelConfig.__dataclass_fields__)
    policy = SADPPolicy(ModelConfig(**{k: v for k, v in pj["network"].items() if k in fields}))
    state = {k: v.float() if v.is_floating_point() else v for k, v in load_torch(str(weights)).items()}
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        raise ExportError(f"{weights}: does not fit the network of {pj_path}: {str(e).splitlines()[0]}") from None
    return policy.eval(), pj


def upgrade_bundle(src: Path, out: Path, precision: str = "fp32") -> dict:
    """`sadp-train upgrade-bundle SRC OUT`: the format-3 bundle of a format-2 or format-3 bundle,
    its graphs exported again by this exporter (a format-3 SRC gets the current graphs, e.g. the
    dense denoiser) from its weights.safetensors (float16 EMA weights) and policy.json, with fresh
    parity fixtures on the raw inputs and noise of SRC's fixtures. Tau, the action space, the
    normaliser and the provenance are kept (plus an `upgraded_from` note). SRC is not changed;
    the other files of SRC (gate.json, loss curves) are copied. Returns how far the new
    references are from SRC's."""
    from safetensors.numpy import load_file

    src, out = Path(src), Path(out)
    if src.resolve() == out.resolve():
        raise ExportError(f"{out}: write the upgraded bundle to a new folder (SRC is kept unchanged)")
    pj_path = src / "policy.json"
    if not pj_path.is_file():
        raise ExportError(f"{pj_path}: missing (not a policy bundle)")
    pj = json.loads(pj_path.read_text())
    fv = pj.get("format_version")
    if fv not in (2, FORMAT_VERSION):
        raise ExportError(f"{pj_path}: format_version {fv} cannot be upgraded (only 2 and {FORMAT_VERSION}: format 1 bundles carry no "
                          "weights.safetensors; re-export them from their checkpoint with `sadp-train export`)")
    fixtures = src / pj.get("parity", {}).get("fixtures", "parity.safetensors")
    if not fixtures.is_file():
        raise ExportError(f"{fixtures}: missing (upgrade-bundle needs the bundle's parity fixtures for their raw inputs)")
    policy, _ = policy_from_bundle(src)
    fx = load_file(str(fixtures))
    raw = {k: fx[k] for k in ("points", "proprio", "task_emb", "subgoal_emb", "subgoal_pos")}
    nz = pj["normaliser"]
    old_parity = json.loads((src / "parity.json").read_text()) if (src / "parity.json").is_file() else {}
    prov = dict(pj.get("provenance", {}))
    tau_choice = prov.pop("tau_choice", f"{pj['tau']}: kept from the format-2 bundle")
    prov["upgraded_from"] = {"format_version": fv, "folder": str(src), "created": prov.get("created"), "git_revision": prov.get("git_revision"),
                             "weights": "weights.safetensors (float16 EMA)",
                             **({"upgraded_from": prov["upgraded_from"]} if "upgraded_from" in prov else {})}
    spec = BundleSpec(normaliser={k: MinMax.from_json(nz[k]) for k in ("points", "proprio", "action")}, action_space=pj["action_space"],
                      text_encoder=pj["text_encoder"], tau=pj["tau"], tau_choice=tau_choice, provenance=prov, raw=raw, noise=fx["noise"],
                      rows={k: old_parity[k] for k in ("dataset_rows", "source_rows") if k in old_parity},
                      observes=pj.get("observes"))
    write_bundle_spec(policy, spec, out, precision=precision)
    for f in sorted(src.iterdir()):
        if f.is_file() and not (out / f.name).exists() and f.suffix != ".onnx":
            shutil.copy2(f, out / f.name)
    new = load_file(str(out / "parity.safetensors"))
    report = {"action_max_abs_diff_vs_src": float(np.abs(new["action"] - fx["action"]).max()),
              "action_max_abs_src": float(np.abs(fx["action"]).max())}
    if "continuation" in fx:
        report["continuation_max_abs_diff_vs_src"] = float(np.abs(new["continuation"] - fx["continuation"]).max())
    return report
