"""Per-dimension min–max normalisation to [-1, 1] (DP3's LinearNormalizer, "limits" mode).

x_n = 2 (x - min) / (max - min) - 1. A dimension whose range is below 1e-4 (e.g. a constant
gripper) is widened to [centre - 1, centre + 1] when fitted, so the same formula maps it to
x - centre (DP3 maps it to x - min); the stored min/max are always usable as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RANGE_EPS = 1e-4


@dataclass
class MinMax:
    min: np.ndarray
    max: np.ndarray

    @staticmethod
    def fit(x: np.ndarray) -> "MinMax":
        x = x.reshape(-1, x.shape[-1]).astype(np.float64)
        lo, hi = x.min(axis=0), x.max(axis=0)
        flat = (hi - lo) < RANGE_EPS
        centre = (hi + lo) / 2
        lo = np.where(flat, centre - 1.0, lo)
        hi = np.where(flat, centre + 1.0, hi)
        return MinMax(lo.astype(np.float32), hi.astype(np.float32))

    def normalise(self, x: np.ndarray) -> np.ndarray:
        return (2.0 * (x - self.min) / (self.max - self.min) - 1.0).astype(np.float32)

    def unnormalise(self, x):
        """Works on numpy arrays and torch tensors."""
        lo, hi = self.min, self.max
        try:
            import torch

            if isinstance(x, torch.Tensor):
                lo, hi = torch.as_tensor(lo, dtype=x.dtype), torch.as_tensor(hi, dtype=x.dtype)
        except ImportError:  # pragma: no cover
            pass
        return (x + 1.0) / 2.0 * (hi - lo) + lo

    def to_json(self) -> dict:
        return {"min": [float(v) for v in self.min], "max": [float(v) for v in self.max]}

    @staticmethod
    def from_json(d: dict) -> "MinMax":
        return MinMax(np.asarray(d["min"], dtype=np.float32), np.asarray(d["max"], dtype=np.float32))
