"""The FiLM U-Net denoiser (unet.py) rewritten for export with few ONNX nodes per call.

The denoiser runs on a chunk of H = 4 steps, so every convolution acts on a fixed, tiny length
(4, 2, 1): it is an affine map of the flattened activation [C * L] and is exported as one `Gemm`
whose matrix is the convolution applied to the unit vectors (`dense_affine`). Linear layers that
follow each other with nothing between them — the input transpose, the strided down-sampling
conv, the transposed up-sampling conv — are multiplied into the next layer's matrix, so they cost
no node at all. GroupNorm is one `LayerNormalization` over each group of the flattened activation
([B, G, C/G * L], its per-channel weight broadcast as [G, C/G * L]) instead of the exporter's
Shape–Reshape–InstanceNormalization–Reshape–Mul–Add; the FiLM vector is spread over the horizon
once per call by one `Gather` and cut by one `Split`.

Same inputs and outputs as `ConditionalUnet1D.forward_film` (sample [B, H, A], film [B, F]) ->
eps [B, H, A]; the matrices are built in float64 and stored in float32, so the graph agrees with
the PyTorch network to float32 rounding (export.py checks it against `forward_film`).
ONNX Runtime's optimiser turns the 352 exported nodes of the default per-task network (down_dims
[32, 64]) into 220 per call; this module's graph has 152, which ORT keeps (docs/PERFORMANCE.md,
#19).
"""

from __future__ import annotations

import copy
from typing import Callable

import torch
from torch import nn
from torch.nn import functional as F

from sadp_train.unet import ConditionalResidualBlock1D, ConditionalUnet1D, Conv1dBlock

Affine = Callable[[torch.Tensor], torch.Tensor]


def dense_affine(f: Affine, n_in: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(W [n_out, n_in], b [n_out]) with f(z) = z W^T + b for an affine `f` of flat rows
    [N, n_in] -> [N, n_out], read off f at 0 and at the unit vectors (float64)."""
    with torch.no_grad():
        b = f(torch.zeros(1, n_in, dtype=torch.float64))[0]
        w = f(torch.eye(n_in, dtype=torch.float64)) - b
    return w.T.contiguous(), b


class _GroupLayerNorm(torch.autograd.Function):
    """GroupNorm of x [B, G, D] as one ONNX LayerNormalization over the last axis with a
    [G, D] scale and bias (ONNX broadcasts them: Y = Normalized * Scale + B)."""

    @staticmethod
    def forward(ctx, x, weight, bias, eps: float):  # noqa: ARG004 (autograd signature)
        return F.layer_norm(x, (x.shape[-1],), eps=eps) * weight + bias

    @staticmethod
    def symbolic(g, x, weight, bias, eps: float):
        return g.op("LayerNormalization", x, weight, bias, axis_i=-1, epsilon_f=eps)


class _Gemm(nn.Module):
    """An affine map of flat rows, stored in float32 (exported as Gemm)."""

    def __init__(self, f: Affine, n_in: int) -> None:
        super().__init__()
        w, b = dense_affine(f, n_in)
        self.register_buffer("w", w.float())
        self.register_buffer("b", b.float())

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return F.linear(z, self.w, self.b)


class _DenseConvBlock(nn.Module):
    """Conv1dBlock (Conv1d -> GroupNorm -> Mish) on a flat input whose pending linear layers
    `pre` (flat [N, n_in] -> [N, C, L], float64) are folded into the convolution."""

    def __init__(self, block: Conv1dBlock, pre: Affine, n_in: int, length: int) -> None:
        super().__init__()
        conv, gn = block[0], block[1]
        self.gemm = _Gemm(lambda z: conv(pre(z)).flatten(1), n_in)
        c, groups = conv.out_channels, gn.num_groups
        self.shape = (groups, c // groups * length)

        def spread(v: torch.Tensor) -> torch.Tensor:  # per channel -> per element of each group
            return v.detach().reshape(groups, c // groups, 1).expand(-1, -1, length).reshape(self.shape).float().contiguous()

        self.register_buffer("gn_w", spread(gn.weight))
        self.register_buffer("gn_b", spread(gn.bias))
        self.eps = float(gn.eps)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        y = self.gemm(z).reshape(-1, *self.shape)
        y = _GroupLayerNorm.apply(y, self.gn_w, self.gn_b, self.eps)
        return F.mish(y.reshape(-1, self.shape[0] * self.shape[1]))


def _unflat(channels: int, length: int) -> Affine:
    return lambda z: z.reshape(-1, channels, length)


class _DenseResBlock(nn.Module):
    """ConditionalResidualBlock1D on flat rows: block1, FiLM (scale, bias spread over L), block2,
    plus the residual (a Gemm when it is a conv or when `pre` is pending, else the input)."""

    def __init__(self, res: ConditionalResidualBlock1D, pre: Affine | None, n_in: int, length: int) -> None:
        super().__init__()
        c = res.out_channels
        first = pre or _unflat(n_in // length, length)
        self.block1 = _DenseConvBlock(res.block1, first, n_in, length)
        self.block2 = _DenseConvBlock(res.block2, _unflat(c, length), c * length, length)
        residual = res.residual
        if pre is None and isinstance(residual, nn.Identity):
            self.residual = None
        else:
            self.residual = _Gemm(lambda z: residual(first(z)).flatten(1), n_in)

    def forward(self, z: torch.Tensor, scale: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        out = self.block2(self.block1(z) * scale + bias)
        return out + (z if self.residual is None else self.residual(z))


class DenseUnet1D(nn.Module):
    """(sample [B, H, A], film [B, F]) -> eps [B, H, A], the same function as
    `unet.forward_film(sample, film)` with every convolution a Gemm over the flattened chunk.
    `unet` is not changed (the matrices are built from a float64 copy)."""

    def __init__(self, unet: ConditionalUnet1D, horizon: int) -> None:
        super().__init__()
        u = copy.deepcopy(unet).double().eval()
        action = u.final[1].out_channels
        self.chunk = (horizon, action)
        self.blocks = nn.ModuleList()
        film_index: list[torch.Tensor] = []
        offset = 0

        def add_block(res: ConditionalResidualBlock1D, pre: Affine | None, n_in: int, length: int) -> int:
            nonlocal offset
            c = res.out_channels
            self.blocks.append(_DenseResBlock(res, pre, n_in, length))
            for part in range(2):  # its scale, then its bias: each channel repeated over L
                film_index.append(torch.arange(offset + part * c, offset + (part + 1) * c).repeat_interleave(length))
            offset += 2 * c
            return c * length

        def then(module: nn.Module, c: int, length: int) -> Affine:
            """The flat activation [N, c * length] through the linear `module` (a pending layer)."""
            return lambda z: module(z.reshape(-1, c, length))

        # The input transpose [B, H, A] -> [B, A, H] is the first block's pending layer.
        pre: Affine | None = lambda z: z.reshape(-1, horizon, action).transpose(1, 2)  # noqa: E731
        n, length, skips = horizon * action, horizon, []
        for res1, res2, down in u.down:
            n = add_block(res2, None, add_block(res1, pre, n, length), length)
            skips.append(n)
            pre = None if isinstance(down, nn.Identity) else then(down, res2.out_channels, length)
            length = length if pre is None else (length - 1) // 2 + 1
        for res in u.mid:
            n = add_block(res, pre, n, length)
            pre = None
        for res1, res2, up in u.up:
            skip = skips.pop()
            cat = None if pre is None else (  # a pending up-sampling applies to the first part only
                lambda z, p=pre, n=n, s=skip, L=length: torch.cat((p(z[:, :n]), z[:, n:].reshape(-1, s // L, L)), dim=1))
            n = add_block(res2, None, add_block(res1, cat, n + skip, length), length)
            pre, length = then(up, res2.out_channels, length), 2 * length
        final_block, final_conv = u.final[0], u.final[1]
        self.final_block = _DenseConvBlock(final_block, pre or _unflat(n // length, length), n, length)
        c = final_block[0].out_channels
        self.final_conv = _Gemm(lambda z: final_conv(z.reshape(-1, c, length)).transpose(1, 2).flatten(1), c * length)
        self.levels = (len(u.down), len(u.mid), len(u.up))
        self.register_buffer("film_index", torch.cat(film_index))
        self.film_sizes = [len(i) for i in film_index]

    def forward(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        pieces = iter(torch.split(film[:, self.film_index], self.film_sizes, dim=1))
        blocks = iter(self.blocks)

        def res(z: torch.Tensor) -> torch.Tensor:
            return next(blocks)(z, next(pieces), next(pieces))

        down, mid, up = self.levels
        z = sample.reshape(-1, self.chunk[0] * self.chunk[1])
        skips = []
        for _ in range(down):
            z = res(res(z))
            skips.append(z)
        for _ in range(mid):
            z = res(z)
        for _ in range(up):
            z = res(res(torch.cat((z, skips.pop()), dim=1)))
        return self.final_conv(self.final_block(z)).reshape(-1, *self.chunk)
