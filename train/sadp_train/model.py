"""The SADP network (paper §III-B) and its ablations.

Observation encoder (DP3): per-point MLP + max-pool → 64-d per observation step, proprio MLP →
64-d per step, flattened over N_obs. The task instruction and the active subgoal each get their own
projection (E → 128). The global condition c is the concatenation; the U-Net denoiser takes c by
FiLM; the continuation head is p_t = sigmoid(W c + b).

Variants (policy.json `variant`):
- `sadp`: c = [obs, task, subgoal text]; head on c.
- `task_only`: c = [obs, task]; no subgoal input, no head (the TARAD-like baseline).
- `no_sg_action`: c = [obs, task] for the action branch; the subgoal text enters only the head,
  whose input is [c ; subgoal] (paper Table IV "w/o SG-Action": subgoal removed from the action
  branch, head kept).
- `sg_index`: like `sadp` with a learned embedding of the subgoal ordinal instead of its text.
- `sg_action_only`: like `sadp` without the head (oracle switching).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from sadp_train.unet import ConditionalUnet1D

VARIANTS = ("sadp", "task_only", "no_sg_action", "sg_index", "sg_action_only")


@dataclass
class ModelConfig:
    """Network shape; stored in checkpoints and policy.json."""

    variant: str = "sadp"
    n_obs: int = 2
    horizon: int = 4
    n_points: int = 512
    proprio_dim: int = 20
    action_dim: int = 8
    text_dim: int = 384
    max_subgoals: int = 32
    point_channels: tuple[int, ...] = (64, 128, 256)
    point_out: int = 64
    state_out: int = 64
    text_out: int = 128
    # The per-task default (docs/PERFORMANCE.md): two levels for H = 4 (4 -> 2), 0.90 M parameters,
    # 3.6 MB of ONNX; the multi-task bundle of format 1 used (64, 128, 256) with a 128-d step
    # embedding (6.45 M parameters, 26 MB).
    down_dims: tuple[int, ...] = (32, 64)
    step_embed_dim: int = 64
    kernel: int = 5
    groups: int = 8

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant {self.variant!r} is not one of {', '.join(VARIANTS)}")
        self.point_channels = tuple(self.point_channels)
        self.down_dims = tuple(self.down_dims)

    @property
    def has_head(self) -> bool:
        return self.variant in ("sadp", "no_sg_action", "sg_index")

    @property
    def subgoal_input(self) -> str:
        """"text" (subgoal_emb), "index" (subgoal_pos) or "none"."""
        return {"task_only": "none", "sg_index": "index"}.get(self.variant, "text")

    @property
    def obs_dim(self) -> int:
        return self.n_obs * (self.point_out + self.state_out)

    @property
    def cond_dim(self) -> int:
        sub = self.text_out if self.variant in ("sadp", "sg_index", "sg_action_only") else 0
        return self.obs_dim + self.text_out + sub

    def to_dict(self) -> dict:
        d = asdict(self)
        d["point_channels"] = list(self.point_channels)
        d["down_dims"] = list(self.down_dims)
        return d

    @staticmethod
    def tiny(**kw) -> "ModelConfig":
        """A small network for tests and smoke runs."""
        base = dict(point_channels=(16, 32, 32), point_out=32, state_out=16, text_out=32, down_dims=(16, 32, 64), step_embed_dim=32)
        base.update(kw)
        return ModelConfig(**base)


class PointEncoder(nn.Module):
    """DP3's MLP point encoder: per-point Linear-LN-ReLU stack, max-pool, Linear + LN."""

    def __init__(self, channels: tuple[int, ...], out: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        cin = 3
        for c in channels:
            layers += [nn.Linear(cin, c), nn.LayerNorm(c), nn.ReLU()]
            cin = c
        self.mlp = nn.Sequential(*layers)
        self.proj = nn.Sequential(nn.Linear(cin, out), nn.LayerNorm(out))

    def forward(self, points: torch.Tensor) -> torch.Tensor:  # [M,P,3] -> [M,out]
        return self.proj(self.mlp(points).amax(dim=1))


def _mlp(cin: int, hidden: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(cin, hidden), nn.ReLU(), nn.Linear(hidden, out))


class ObsEncoder(nn.Module):
    """(points, proprio, task_emb, subgoal) -> (cond for the denoiser, head input or None)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.points = PointEncoder(cfg.point_channels, cfg.point_out)
        self.state = _mlp(cfg.proprio_dim, cfg.state_out, cfg.state_out)
        self.task = _mlp(cfg.text_dim, cfg.text_out, cfg.text_out)
        if cfg.subgoal_input == "text":
            self.subgoal = _mlp(cfg.text_dim, cfg.text_out, cfg.text_out)
        elif cfg.subgoal_input == "index":
            self.subgoal_index = nn.Embedding(cfg.max_subgoals, cfg.text_out)
        self.head = nn.Linear(cfg.cond_dim + (cfg.text_out if cfg.variant == "no_sg_action" else 0), 1) if cfg.has_head else None

    def forward(
        self,
        points: torch.Tensor,
        proprio: torch.Tensor,
        task_emb: torch.Tensor,
        subgoal: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        cond, head_in = self.features(points, proprio, task_emb, subgoal)
        logit = self.head(head_in).squeeze(-1) if self.head is not None else None
        return cond, logit

    def features(
        self,
        points: torch.Tensor,
        proprio: torch.Tensor,
        task_emb: torch.Tensor,
        subgoal: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(global condition c, the continuation head's input or None for head-less variants)."""
        b, n = points.shape[0], points.shape[1]
        pf = self.points(points.reshape(b * n, points.shape[2], 3)).reshape(b, n, -1)
        sf = self.state(proprio.reshape(b * n, -1)).reshape(b, n, -1)
        parts = [torch.cat([pf, sf], dim=-1).reshape(b, -1), self.task(task_emb)]
        sg = None
        if self.cfg.subgoal_input == "text":
            sg = self.subgoal(subgoal)
        elif self.cfg.subgoal_input == "index":
            idx = subgoal.to(torch.int64).clamp(0, self.cfg.max_subgoals - 1)
            sg = self.subgoal_index(idx)
        if sg is not None and self.cfg.variant != "no_sg_action":
            parts.append(sg)
        cond = torch.cat(parts, dim=-1)
        if self.head is None:
            return cond, None
        return cond, (torch.cat([cond, sg], dim=-1) if self.cfg.variant == "no_sg_action" else cond)


class SADPPolicy(nn.Module):
    """Observation encoder + continuation head + U-Net denoiser."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = ObsEncoder(cfg)
        self.denoiser = ConditionalUnet1D(
            cfg.action_dim, cfg.cond_dim, cfg.down_dims, cfg.step_embed_dim, cfg.kernel, cfg.groups
        )

    def forward(self, batch: dict, noisy: torch.Tensor, timestep: torch.Tensor, draws: int = 1) -> tuple[torch.Tensor, torch.Tensor | None]:
        """eps for `noisy` [B*draws,H,A] (draw k of observation i at row i*draws + k), head logit [B].

        Each observation is encoded once; its condition is repeated for its `draws` noise samples."""
        cond, logit = self.encoder(batch["points"], batch["proprio"], batch["task_emb"], subgoal_arg(self.cfg, batch))
        if draws > 1:
            cond = cond.repeat_interleave(draws, dim=0)
        return self.denoiser(noisy, timestep, cond), logit


def subgoal_arg(cfg: ModelConfig, batch: dict) -> torch.Tensor | None:
    """The subgoal tensor this variant consumes from a batch."""
    return {"text": batch.get("subgoal_emb"), "index": batch.get("subgoal_pos"), "none": None}[cfg.subgoal_input]


def n_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


__all__ = ["ModelConfig", "SADPPolicy", "ObsEncoder", "PointEncoder", "VARIANTS", "n_parameters", "subgoal_arg"]
