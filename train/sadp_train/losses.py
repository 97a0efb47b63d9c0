"""Loss pieces of paper §III-B: focal loss of the continuation head, the lambda warm-up."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def focal_loss(logit: torch.Tensor, y: torch.Tensor, beta: float = 0.25, gamma: float = 2.0) -> torch.Tensor:
    """Mean of -beta (1-p)^gamma y log p - (1-beta) p^gamma (1-y) log(1-p), p = sigmoid(logit).

    y = 1 means "continue the subgoal", y = 0 marks the last frame of a segment (the rare class,
    weighted by 1 - beta = 0.75). Computed from logits with log-sigmoid for stability.
    """
    y = y.to(logit.dtype)
    p = torch.sigmoid(logit)
    pos = -beta * (1 - p) ** gamma * y * F.logsigmoid(logit)
    neg = -(1 - beta) * p ** gamma * (1 - y) * F.logsigmoid(-logit)
    return (pos + neg).mean()


def lambda_at(step: int, total_steps: int, lambda_max: float) -> float:
    """Continuation-loss weight: linear 0 → lambda_max over the first half of training, then flat.

    The paper ramps over the first 1000 of 2000 epochs; here over the first half of the optimiser
    steps (the same thing at step resolution).
    """
    if total_steps <= 0:
        return lambda_max
    half = total_steps / 2
    return lambda_max * min(1.0, step / half)


def cosine_lr_factor(step: int, total_steps: int, warmup_steps: int) -> float:
    """Linear warm-up then cosine decay to 0 (diffusers `get_cosine_schedule_with_warmup`)."""
    import math

    if step < warmup_steps:
        return step / max(1, warmup_steps)
    progress = (step - warmup_steps) / max(1, total_steps - warmup_steps)
    return max(0.0, 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress))))
