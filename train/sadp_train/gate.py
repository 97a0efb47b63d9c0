"""The open-loop gate: first-action error and continuation scores on held-out demonstrations.

On up to 256 held-out frames (a fixed, evenly spaced subset; fixed noise seed; the EMA weights):
DDIM-sample the chunk exactly as the runtime does, compose its first action to an absolute pose
(actions.compose, with the runtime's clamp) and compare it with the demonstrated command of that
frame. Rows report

- `pos_err_mm_median`, `pos_err_mm_p90`, `over_30mm` (share of frames whose first action is more
  than 30 mm from the demonstrated command), `rot_err_deg_median`;
- `gripper_agreement`: share of frames where predicted and demonstrated gripper are on the same
  side of 0.5;
- continuation at `tau` (predict "switch" where p_t < tau): `bacc` (balanced accuracy of the two
  classes), `f1_switch` (F1 of the switch class, label 0), `recall_switch`; and the same at the tau
  that maximises F1 (`best_tau`, `best_f1_switch`, `best_bacc`).

It costs one encoder pass and 10 denoiser passes over at most 256 frames: about a second on 2 cores.
"""

from __future__ import annotations

import numpy as np
import torch

from sadp_train.actions import compose
from sadp_train.model import SADPPolicy, subgoal_arg
from sadp_train.rotation import relative_rotvec, rotation_angle
from sadp_train.scheduler import DDIM

GATE_FRAMES = 256
GATE_NOISE_SEED = 20261216
OVER_MM = 30.0
DEFAULT_TAU = 0.2


def continuation_scores(p: np.ndarray, label: np.ndarray, tau: float) -> dict:
    """Balanced accuracy and F1 of the switch class (label 0), predicting switch where p < tau."""
    p, label = np.asarray(p, dtype=np.float64), np.asarray(label)
    pred_switch = p < tau
    switch = label == 0
    tp = int((pred_switch & switch).sum())
    fp = int((pred_switch & ~switch).sum())
    fn = int((~pred_switch & switch).sum())
    tn = int((~pred_switch & ~switch).sum())
    recall = tp / (tp + fn) if tp + fn else float("nan")
    specificity = tn / (tn + fp) if tn + fp else float("nan")
    precision = tp / (tp + fp) if tp + fp else 0.0
    f1 = 2 * precision * recall / (precision + recall) if tp and (precision + recall) > 0 else 0.0
    parts = [v for v in (recall, specificity) if np.isfinite(v)]
    return {"bacc": float(np.mean(parts)) if parts else float("nan"), "f1_switch": float(f1),
            "recall_switch": float(recall), "precision_switch": float(precision)}


def best_tau(p: np.ndarray, label: np.ndarray) -> tuple[float, dict]:
    """The tau (midpoint between consecutive distinct scores) that maximises F1 of the switch class."""
    vals = np.unique(np.asarray(p, dtype=np.float64))
    cands = np.concatenate([[vals[0] + 1e-9], (vals[1:] + vals[:-1]) / 2, [vals[-1] + 1e-9]]) if len(vals) else np.array([DEFAULT_TAU])
    best, best_scores = float(cands[0]), continuation_scores(p, label, float(cands[0]))
    for c in cands[1:]:
        s = continuation_scores(p, label, float(c))
        if s["f1_switch"] > best_scores["f1_switch"]:
            best, best_scores = float(c), s
    return best, best_scores


def gate_metrics(first: np.ndarray, demo: np.ndarray, p: np.ndarray | None, label: np.ndarray, tau: float) -> dict:
    """Gate numbers from composed first actions [M,8], demonstrated commands [M,8], scores [M]."""
    err_mm = np.linalg.norm(first[:, :3] - demo[:, :3], axis=1) * 1000.0
    rot_deg = np.degrees(rotation_angle(relative_rotvec(first[:, 3:7], demo[:, 3:7])))
    row = {
        "frames": int(len(err_mm)),
        "pos_err_mm_median": float(np.median(err_mm)),
        "pos_err_mm_p90": float(np.percentile(err_mm, 90)),
        "over_30mm": float((err_mm > OVER_MM).mean()),
        "rot_err_deg_median": float(np.median(rot_deg)),
        "gripper_agreement": float(((first[:, 7] > 0.5) == (demo[:, 7] > 0.5)).mean()),
    }
    if p is not None:
        row["tau"] = float(tau)
        row.update(continuation_scores(p, label, tau))
        bt, bs = best_tau(p, label)
        row.update({"best_tau": bt, "best_f1_switch": bs["f1_switch"], "best_bacc": bs["bacc"]})
        row["boundaries"] = int((np.asarray(label) == 0).sum())
    # JSON has no NaN (no boundary or no continue frame among the held-out frames): null.
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()}


class Gate:
    """A fixed held-out subset (from one or more (TrainingSet, rows) sources) and its noise."""

    def __init__(self, sources: list, action_space: dict, tau: float = DEFAULT_TAU, frames: int = GATE_FRAMES) -> None:
        self.sources, self.action_space, self.tau = [], action_space, tau
        total = sum(len(rows) for _, rows in sources)
        self.n = min(frames, total)
        if self.n == 0:
            return
        pick = set(np.linspace(0, total - 1, num=self.n).round().astype(int).tolist())
        offset = 0
        for data, rows in sources:
            mine = [int(rows[i - offset]) for i in sorted(pick) if offset <= i < offset + len(rows)]
            offset += len(rows)
            if mine:
                self.sources.append((data, torch.as_tensor(mine, dtype=torch.int64)))
        self.n = sum(len(r) for _, r in self.sources)
        self.demo = np.concatenate([d.absolute_chunks[r.numpy(), 0] for d, r in self.sources])
        self.observed = np.concatenate([d.observed_tcp[r.numpy()] for d, r in self.sources])
        self.label = np.concatenate([d.raw["continuation"][r.numpy()] for d, r in self.sources])
        self.noise_seed = GATE_NOISE_SEED

    def __bool__(self) -> bool:
        return self.n > 0

    @torch.no_grad()
    def evaluate(self, policy: SADPPolicy, normaliser) -> dict:
        """The gate row for `policy` (use the EMA weights) in float32 on the CPU."""
        was_training = policy.training
        policy.eval()
        dev = next(policy.parameters()).device
        ddim = DDIM()
        cfg = policy.cfg
        gen = torch.Generator().manual_seed(self.noise_seed)
        chunks, ps = [], []
        for data, rows in self.sources:
            b = {k: v.to(dev) for k, v in data.batch(rows).items()}
            cond, logit = policy.encoder(b["points"], b["proprio"], b["task_emb"], subgoal_arg(cfg, b))
            noise = torch.randn((len(rows), cfg.horizon, cfg.action_dim), generator=gen).to(dev)
            x = ddim.sample(lambda s, t, c: policy.denoiser(s, t.to(dev), c), noise, cond)
            chunks.append(normaliser["action"].unnormalise(x.float().cpu().numpy().astype(np.float64)))
            if logit is not None:
                ps.append(torch.sigmoid(logit).float().cpu().numpy())
        policy.train(was_training)
        composed = compose(np.concatenate(chunks), self.observed, self.action_space)
        p = np.concatenate(ps) if ps else None
        return gate_metrics(composed[:, 0], self.demo, p, self.label, self.tau)


def format_row(row: dict) -> str:
    """One line for the log / tqdm progress."""

    def f(key: str, fmt: str = ".2f", scale: float = 1.0) -> str:
        v = row.get(key)
        return "n/a" if v is None else format(v * scale, fmt)

    s = (f"first action {f('pos_err_mm_median', '.1f')} mm median, {f('pos_err_mm_p90', '.1f')} mm p90, "
         f"{f('over_30mm', '.0f', 100)}% > 30 mm, gripper {f('gripper_agreement', '.0f', 100)}%")
    if "f1_switch" in row:
        s += (f"; continuation @tau {f('tau')}: BAcc {f('bacc')} F1 {f('f1_switch')} "
              f"(best tau {f('best_tau')}: F1 {f('best_f1_switch')})")
    return s
