"""DDIM (Song et al.) as diffusers' DDIMScheduler computes it, for epsilon prediction.

Settings of DP3 / SADP: 100 training steps, 10 inference steps ("leading" spacing: 90, 80, …, 0),
beta_schedule squaredcos_cap_v2, clip_sample (range 1), set_alpha_to_one, steps_offset 0, eta 0.
Arithmetic is float32 like diffusers, so the Rust runtime can reproduce it from policy.json's
`alphas_cumprod` and `timesteps`.
"""

from __future__ import annotations

import math

import torch


def squaredcos_cap_v2_betas(num_train_timesteps: int, max_beta: float = 0.999) -> torch.Tensor:
    """Glide's cosine schedule (diffusers `betas_for_alpha_bar`, cosine transform)."""

    def alpha_bar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    betas = []
    for i in range(num_train_timesteps):
        t1, t2 = i / num_train_timesteps, (i + 1) / num_train_timesteps
        betas.append(min(1 - alpha_bar(t2) / alpha_bar(t1), max_beta))
    return torch.tensor(betas, dtype=torch.float32)


class DDIM:
    """Training noise (`add_noise`) and the deterministic DDIM reverse step (`step`)."""

    def __init__(
        self,
        num_train_timesteps: int = 100,
        num_inference_steps: int = 10,
        clip_sample: bool = True,
        clip_sample_range: float = 1.0,
        set_alpha_to_one: bool = True,
    ) -> None:
        self.num_train_timesteps = num_train_timesteps
        self.num_inference_steps = num_inference_steps
        self.clip_sample = clip_sample
        self.clip_sample_range = clip_sample_range
        self.set_alpha_to_one = set_alpha_to_one
        self.betas = squaredcos_cap_v2_betas(num_train_timesteps)
        self.alphas_cumprod = torch.cumprod(1.0 - self.betas, dim=0)
        self.final_alpha_cumprod = torch.tensor(1.0) if set_alpha_to_one else self.alphas_cumprod[0]
        ratio = num_train_timesteps // num_inference_steps
        self.step_ratio = ratio
        self.timesteps = [i * ratio for i in range(num_inference_steps)][::-1]

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        acp = self.alphas_cumprod.to(x0.device)[t].to(x0.dtype)
        shape = (-1,) + (1,) * (x0.dim() - 1)
        return acp.sqrt().reshape(shape) * x0 + (1 - acp).sqrt().reshape(shape) * noise

    def step(self, eps: torch.Tensor, t: int, sample: torch.Tensor) -> torch.Tensor:
        """One reverse step from timestep t (epsilon prediction, eta = 0)."""
        prev_t = t - self.step_ratio
        a_t = self.alphas_cumprod[t]
        a_prev = self.alphas_cumprod[prev_t] if prev_t >= 0 else self.final_alpha_cumprod
        b_t = 1 - a_t
        x0 = (sample - b_t ** 0.5 * eps) / a_t ** 0.5
        if self.clip_sample:
            x0 = x0.clamp(-self.clip_sample_range, self.clip_sample_range)
        direction = (1 - a_prev) ** 0.5 * eps
        return a_prev ** 0.5 * x0 + direction

    def sample(self, denoise, noise: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """Run the 10-step loop from `noise` with `denoise(sample, timestep[B], cond)`."""
        x = noise
        for t in self.timesteps:
            ts = torch.full((x.shape[0],), t, dtype=torch.int64)
            x = self.step(denoise(x, ts, cond), t, x)
        return x

    def to_json(self) -> dict:
        return {
            "kind": "ddim",
            "num_train_timesteps": self.num_train_timesteps,
            "num_inference_steps": self.num_inference_steps,
            "beta_schedule": "squaredcos_cap_v2",
            "clip_sample": self.clip_sample,
            "clip_sample_range": self.clip_sample_range,
            "set_alpha_to_one": self.set_alpha_to_one,
            "steps_offset": 0,
            "timestep_spacing": "leading",
            "prediction_type": "epsilon",
            "eta": 0.0,
            "timesteps": self.timesteps,
            "alphas_cumprod": [float(a) for a in self.alphas_cumprod],
        }
