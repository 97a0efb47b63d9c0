"""FiLM-conditioned 1-D U-Net of Chi et al. (Diffusion Policy), as used by DP3.

Residual blocks: Conv1d → GroupNorm → Mish twice, with a FiLM (per-channel scale and bias) from
the condition [diffusion-step embedding ; global condition] after the first conv. The FiLM splits
into a timestep part and a condition part (`film_step`, `film_cond`, `forward_film`): what a
format-3 bundle runs. With H = 4 only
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
        return self.forward_film(x, self.cond_encoder(cond))

    def forward_film(self, x: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """The block with its FiLM [B, 2*cout] (scales, then biases) already computed."""
        out = self.block1(x)
        film = film.unsqueeze(-1)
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
        c = torch.cat([self.step_encoder(timestep), cond], dim=-1)
        return self._run(sample, [res.cond_encoder(c) for res in self.blocks()])

    def blocks(self) -> list[ConditionalResidualBlock1D]:
        """The residual blocks in the order the forward pass runs them (the FiLM vector's order)."""
        out = []
        for res1, res2, _ in self.down:
            out += [res1, res2]
        out += list(self.mid)
        for res1, res2, _ in self.up:
            out += [res1, res2]
        return out

    @property
    def film_dim(self) -> int:
        """Width F of the concatenated FiLM vector: 2 * cout per block."""
        return sum(2 * b.out_channels for b in self.blocks())

    # FiLM hoisting (bundle format 3). Mish is elementwise, so each block's
    # Linear(Mish([step_emb(t); cond])) = W_t Mish(step_emb(t)) + b + W_c Mish(cond): a part that
    # depends only on t (10 values per schedule, computed once at load) and one that depends only
    # on cond (once per control step). The denoiser then takes their sum.

    def film_parts(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Every block's FiLM Linear, concatenated in block order and split at the step embedding:
        (W_t [F, step_embed_dim], b [F], W_c [F, C])."""
        lin = [b.cond_encoder[1] for b in self.blocks()]
        w = torch.cat([m.weight for m in lin], dim=0)
        s = self.step_encoder[-1].out_features
        return w[:, :s], torch.cat([m.bias for m in lin], dim=0), w[:, s:]

    def film_step(self, timestep: torch.Tensor, parts=None) -> torch.Tensor:
        """[B] int64 -> [B, F]: W_t Mish(step_emb(t)) + b (`parts`: film_parts(), precomputed)."""
        w_t, b, _ = parts if parts is not None else self.film_parts()
        return nn.functional.linear(nn.functional.mish(self.step_encoder(timestep)), w_t, b)

    def film_cond(self, cond: torch.Tensor, parts=None) -> torch.Tensor:
        """[B, C] -> [B, F]: W_c Mish(cond)."""
        _, _, w_c = parts if parts is not None else self.film_parts()
        return nn.functional.linear(nn.functional.mish(cond), w_c)

    def forward_film(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """eps from the sample and the FiLM vector film_step(t) + film_cond(cond) [B, F]."""
        widths = [2 * b.out_channels for b in self.blocks()]
        return self._run(sample, list(torch.split(film, widths, dim=-1)))

    def _run(self, sample: torch.Tensor, films: list[torch.Tensor]) -> torch.Tensor:
        """The U-Net with each block's FiLM given, in `blocks()` order."""
        film = iter(films)
        x = sample.transpose(1, 2)  # [B,A,H]
        skips = []
        for res1, res2, down in self.down:
            x = res2.forward_film(res1.forward_film(x, next(film)), next(film))
            skips.append(x)
            x = down(x)
        for res in self.mid:
            x = res.forward_film(x, next(film))
        for res1, res2, up in self.up:
            x = torch.cat((x, skips.pop()), dim=1)
            x = res2.forward_film(res1.forward_film(x, next(film)), next(film))
            x = up(x)
        return self.final(x).transpose(1, 2)
