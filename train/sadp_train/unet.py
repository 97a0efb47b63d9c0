"""FiLM-conditioned 1-D U-Net of Chi et al. (Diffusion Policy), as used by DP3.

Residual blocks: Conv1d → GroupNorm → Mish twice, with a FiLM (per-channel scale and bias) from
the condition [diffusion-step embedding ; global condition] after the first conv. With H = 4 only
three levels fit (4 → 2 → 1), so `down_dims` has three entries by default.
"""

from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalPosEmb(nn.Module):
    """Sinusoidal embedding of the (integer) diffusion step."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        half = dim // 2
        scale = math.log(10000) / (half - 1)
        self.register_buffer("freqs", torch.exp(torch.arange(half) * -scale), persistent=False)

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        x = t.to(torch.float32)[:, None] * self.freqs[None, :]
        return torch.cat((x.sin(), x.cos()), dim=-1)


class Conv1dBlock(nn.Sequential):
    """Conv1d → GroupNorm → Mish."""

    def __init__(self, cin: int, cout: int, kernel: int, groups: int) -> None:
        super().__init__(
            nn.Conv1d(cin, cout, kernel, padding=kernel // 2),
            nn.GroupNorm(groups, cout),
            nn.Mish(),
        )


class ConditionalResidualBlock1D(nn.Module):
    """Two conv blocks with FiLM (scale and bias) from `cond` between them, plus a residual."""

    def __init__(self, cin: int, cout: int, cond_dim: int, kernel: int, groups: int) -> None:
        super().__init__()
        self.block1 = Conv1dBlock(cin, cout, kernel, groups)
        self.block2 = Conv1dBlock(cout, cout, kernel, groups)
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, cout * 2))
        self.out_channels = cout
        self.residual = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        out = self.block1(x)
        film = self.cond_encoder(cond).unsqueeze(-1)
        scale, bias = film[:, : self.out_channels], film[:, self.out_channels :]
        out = scale * out + bias
        out = self.block2(out)
        return out + self.residual(x)


class ConditionalUnet1D(nn.Module):
    """eps_theta(sample [B,H,A], timestep [B], global_cond [B,C]) -> [B,H,A]."""

    def __init__(
        self,
        input_dim: int,
        global_cond_dim: int,
        down_dims: tuple[int, ...] = (64, 128, 256),
        step_embed_dim: int = 128,
        kernel: int = 5,
        groups: int = 8,
    ) -> None:
        super().__init__()
        dims = [input_dim, *down_dims]
        in_out = list(zip(dims[:-1], dims[1:]))
        cond_dim = step_embed_dim + global_cond_dim
        self.step_encoder = nn.Sequential(
            SinusoidalPosEmb(step_embed_dim),
            nn.Linear(step_embed_dim, step_embed_dim * 4),
            nn.Mish(),
            nn.Linear(step_embed_dim * 4, step_embed_dim),
        )

        def block(a: int, b: int) -> ConditionalResidualBlock1D:
            return ConditionalResidualBlock1D(a, b, cond_dim, kernel, groups)

        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(in_out):
            last = i == len(in_out) - 1
            self.down.append(
                nn.ModuleList(
                    [block(a, b), block(b, b), nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity()]
                )
            )
        mid = down_dims[-1]
        self.mid = nn.ModuleList([block(mid, mid), block(mid, mid)])
        self.up = nn.ModuleList()
        # As in Chi et al.: every up level upsamples; the first level's skip is not used.
        for a, b in reversed(in_out[1:]):
            self.up.append(nn.ModuleList([block(b * 2, a), block(a, a), nn.ConvTranspose1d(a, a, 4, 2, 1)]))
        start = down_dims[0]
        self.final = nn.Sequential(Conv1dBlock(start, start, kernel, groups), nn.Conv1d(start, input_dim, 1))

    def forward(self, sample: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        x = sample.transpose(1, 2)  # [B,A,H]
        c = torch.cat([self.step_encoder(timestep), cond], dim=-1)
        skips = []
        for res1, res2, down in self.down:
            x = res2(res1(x, c), c)
            skips.append(x)
            x = down(x)
        for res in self.mid:
            x = res(x, c)
        for res1, res2, up in self.up:
            x = torch.cat((x, skips.pop()), dim=1)
            x = res2(res1(x, c), c)
            x = up(x)
        return self.final(x).transpose(1, 2)
