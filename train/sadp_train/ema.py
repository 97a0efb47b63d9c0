"""Exponential moving average of the weights (diffusers' EMAModel as DP3 uses it)."""

from __future__ import annotations

import copy

import torch
from torch import nn


class EMA:
    """decay(step) = 1 - (1 + step)^-power, clamped to [0, max_decay]; power 0.75, max 0.9999."""

    def __init__(self, model: nn.Module, power: float = 0.75, max_decay: float = 0.9999) -> None:
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.power, self.max_decay = power, max_decay
        self.step = 0

    def decay(self) -> float:
        step = self.step - 1
        if step <= 0:
            return 0.0
        return max(0.0, min(1 - (1 + step) ** -self.power, self.max_decay))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        self.step += 1
        d = self.decay()
        for e, p in zip(self.model.parameters(), model.parameters()):
            e.mul_(d).add_(p.detach(), alpha=1 - d)
        for e, b in zip(self.model.buffers(), model.buffers()):
            e.copy_(b)

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "step": self.step}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.step = int(state["step"])
